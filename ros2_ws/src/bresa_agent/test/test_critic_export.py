"""The agent's critic export (``critic_export``, on ``bresa_core.critic_file``'s writer) as the controller
loads it: the agent's own risk in env units, through the controller's compiled evaluator."""

import numpy as np
import pytest
import torch

from bresa_controller.critic import TorchScriptCritic


@pytest.fixture(scope="module")
def agent():
    from bresa_agent.config import load_run_config
    from bresa_agent.training.seed_run import build_agent
    from bresa_agent.training.tasks import make_env

    torch.manual_seed(0)
    run = load_run_config("maze", "bresa", overrides=["agent.hidden=[32,16]"])
    return build_agent(run, make_env(run), np.random.default_rng(0))


def test_the_agents_export_gives_the_agents_risk_in_the_controller(agent, tmp_path):
    from bresa_agent.learning.critic_export import export_critic

    with torch.no_grad():  # a critic away from its initial weights, so that the risks spread out
        for p in agent.safety_critic.q.parameters():
            p.mul_(3.0)
    critic = TorchScriptCritic(export_critic(agent, tmp_path / "critic.pt", 7))
    assert critic.evaluator == "compiled" and critic.version == 7
    rng, norm = np.random.default_rng(1), agent.norm
    s = rng.uniform(norm.obs_center - 2 * norm.obs_scale, norm.obs_center + 2 * norm.obs_scale, (50, 12))
    a = rng.uniform(norm.act_center - norm.act_scale, norm.act_center + norm.act_scale, (50, 4))
    risks = np.array([critic.risk(si, ai) for si, ai in zip(s, a)])
    np.testing.assert_allclose(risks, [agent.risk(si, ai) for si, ai in zip(s, a)], atol=1e-5)
    assert risks.std() > 0.05  # the check compares risks that differ, not one constant
    with torch.no_grad():  # the file holds a copy: the agent's next updates do not reach it
        for p in agent.safety_critic.q.parameters():
            p.mul_(0.5)
    assert critic.risk(s[0], a[0]) == risks[0] and agent.risk(s[0], a[0]) != risks[0]


def test_each_sessions_critic_versions_are_newer_than_an_earlier_sessions():
    """A controller that outlives a training loads only newer versions: the next session (a resumed
    training, a model test through the graph) starts above every version the earlier one exported."""
    import time

    from bresa_agent.learning.critic_export import first_version

    earlier = first_version()
    time.sleep(0.002)
    assert first_version() > earlier + 1000 and earlier > 1_700_000_000 * 10**6
