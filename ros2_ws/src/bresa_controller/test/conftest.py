"""The controller tests' shared fixture (helpers they import by name: ``controller_test_helpers``)."""

import numpy as np
import pytest


@pytest.fixture(scope="module")
def critic_file(tmp_path_factory):
    from bresa_agent.config import load_run_config
    from bresa_agent.critic_export import export_critic
    from bresa_agent.tasks import make_env
    from bresa_agent.trainer import build_agent

    run = load_run_config("maze", "bresa", overrides=["agent.hidden=[16,16]"])
    env = make_env(run)
    agent = build_agent(run, env, np.random.default_rng(0))
    return export_critic(agent, tmp_path_factory.mktemp("critic") / "critic.pt", 1)
