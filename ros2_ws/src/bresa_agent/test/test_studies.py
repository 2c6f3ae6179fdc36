"""The shipped study configs are the paper's experiments (Sec. IV), named or given as a path."""
import dataclasses

import pytest

from bresa_agent.config import ConfigError, load_run_config
from bresa_agent.studies import load_study


def test_the_shipped_studies_are_the_papers_experiments():
    specs = {name: load_study(name) for name in ("nav_main", "nav_a_max", "nav_sigma", "nav_gamma_safe", "nav_gamma_task",
                                                 "maze_main", "maze_ours", "maze_from_tip", "maze_slow", "smoke")}
    main = specs["nav_main"]
    assert (len(main.seeds), main.methods, main.episodes) == (12, ("bresa", "baseline"), 120)
    assert main.runs[("default", "bresa")] == load_run_config("nav", "bresa")  # the paper's setup, unchanged
    assert [s.value for s in specs["nav_a_max"].settings] == [1.0, 2.0, 3.0, 4.0]
    sigma = specs["nav_sigma"]
    assert [s.value for s in sigma.settings] == [0.02, 0.04, 0.08] and len(sigma.seeds) == 20
    assert sigma.runs[("sigma_0.08", "baseline")].env.sigma == 0.08
    for name, fixed, value in (("nav_gamma_safe", "gamma_task", 0.94), ("nav_gamma_task", "gamma_safe", 0.65)):
        s = specs[name]
        assert (len(s.seeds), s.episodes) == (24, 120)
        assert all(getattr(run.agent, fixed) == value for run in s.runs.values())
        swept = name.removeprefix("nav_")
        assert all(getattr(s.runs[(st.name, m)].agent, swept) == st.value for st in s.settings for m in s.methods)
    maze = specs["maze_main"]
    assert (len(maze.seeds), maze.episodes, maze.model_test.episodes) == (12, 500, 200)
    assert maze.runs[("default", "bresa")] == load_run_config("maze", "bresa")
    ours = specs["maze_ours"].runs[("ours", "bresa")].agent
    assert (ours.risk_target, ours.segment_every, ours.risk_loss) == ("shielded", 25, "bce")
    tip = specs["maze_from_tip"].runs[("from_tip", "bresa")]
    assert (tip.agent.segment_target, tip.env.minor_action, tip.agent.risk_loss) == ("continuation", "from_tip", "bce")
    slow = specs["maze_slow"].runs[("slow", "bresa")]
    assert dataclasses.replace(slow.env, speed=tip.env.speed, action_time=tip.env.action_time) == tip.env
    assert (slow.env.speed, slow.env.action_time, slow.agent) == (0.05, 1.5, tip.agent)
    smoke = specs["smoke"]
    assert len(smoke.settings) * len(smoke.methods) * len(smoke.seeds) == 8 and smoke.episodes == 3
    with pytest.raises(ConfigError, match="no study"):
        load_study("nav_mian")
