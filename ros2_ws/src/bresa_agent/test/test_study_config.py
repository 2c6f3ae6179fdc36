"""The shipped study configs are the paper's experiments (Sec. IV), named or given as a path."""

import dataclasses

import pytest
import yaml

from bresa_agent.config import ConfigError, load_run_config
from bresa_agent.experiments.study_config import load_study, record_trains


def test_the_shipped_studies_are_the_papers_experiments():
    specs = {
        name: load_study(name)
        for name in (
            "nav_main",
            "nav_a_max",
            "nav_sigma",
            "nav_gamma_safe",
            "nav_gamma_task",
            "maze_main",
            "maze_executed",
            "maze_lock",
            "maze_paper",
            "maze_ours",
            "maze_from_tip",
            "smoke",
        )
    }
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
    default = maze.runs[("default", "bresa")]  # the shipped defaults: maze_from_tip at half the speed
    assert dataclasses.replace(default.env, speed=tip.env.speed, action_time=tip.env.action_time) == tip.env
    assert default.agent.task_action == "intended" and tip.agent.task_action == "executed"
    assert (default.env.speed, default.env.action_time) == (0.05, 1.5)
    assert dataclasses.replace(default.agent, task_action="executed") == tip.agent
    lock = specs["maze_lock"].runs  # its control and its penalty: the defaults of then; its remedy: today's
    assert [lock[(s, "bresa")].agent.task_action for s in ("control", "penalty_terminal", "intended")] == [
        "executed",
        "executed",
        "intended",
    ]
    executed = specs["maze_executed"]  # the defaults before task_action=intended: maze_main's seeds until then
    for method in ("bresa", "baseline"):
        before = executed.runs[("default", method)]
        now = maze.runs[("default", method)]
        assert dataclasses.replace(before, agent=dataclasses.replace(before.agent, task_action="intended")) == now
    paper = specs["maze_paper"].runs[("paper", "bresa")]  # the control: every departure set back
    assert (paper.agent.risk_target, paper.agent.risk_loss, paper.agent.segment_every) == ("task", "mse", 0)
    assert (paper.agent.segment_target, paper.env.minor_action, paper.env.speed) == ("policy", "reference", 0.1)
    assert (
        dataclasses.replace(
            paper.agent,
            risk_target="shielded",
            risk_loss="bce",
            segment_every=25,
            segment_target="continuation",
            task_action="intended",
        )
        == default.agent
    )
    assert dataclasses.replace(paper.env, minor_action="from_tip", speed=0.05, action_time=1.5) == default.env
    assert (ours.segment_target, specs["maze_ours"].runs[("ours", "bresa")].env.speed) == ("policy", 0.1)
    smoke = specs["smoke"]
    assert len(smoke.settings) * len(smoke.methods) * len(smoke.seeds) == 8 and smoke.episodes == 3
    with pytest.raises(ConfigError, match="no study"):
        load_study("nav_mian")


def test_set_goes_last_and_episodes_is_the_studys_own(tmp_path):
    """``bresa study --set`` overrides the settings' own values (as its help says), ``--set episodes=N``
    is the study's length; what would be ignored or repeat another setting's jobs is an error."""
    assert all(run.agent.risk_loss == "mse" for run in load_study("maze_ours", ("agent.risk_loss=mse",)).runs.values())
    short = load_study("smoke", ("episodes=1",))
    assert short.episodes == 1 and {run.episodes for run in short.runs.values()} == {1}
    with pytest.raises(ConfigError, match="the study sweeps env.sigma"):
        load_study("smoke", ("env.sigma=0.05",))

    def study(**changes):
        data = {"study": "s", "task": "nav", "episodes": "1e2", "seeds": 1, "methods": ["bresa"], **changes}
        (tmp_path / "s.yaml").write_text(yaml.safe_dump(data))
        return load_study(tmp_path / "s.yaml")

    swept = study(sweep={"key": "env.sigma", "values": ["1e-2", 0.03]})  # exponent form: numbers (PyYAML: strings)
    assert swept.episodes == 100 and [(s.name, s.value) for s in swept.settings] == [
        ("sigma_0.01", 0.01),
        ("sigma_0.03", 0.03),
    ]
    for changes, message in [
        ({"sweep": {"key": "env.a_max", "values": [1, 1.0]}}, "train the same config"),
        ({"settings": [{"name": "a", "set": ["episodes=5"]}]}, "sets episodes, which is"),
        ({"settings": [{"name": "offline", "set": []}]}, "the study directory's own"),
        ({"settings": [{"name": None, "set": []}]}, "name must be a folder name"),
    ]:
        with pytest.raises(ConfigError, match=message):
            study(**changes)


def test_a_setting_may_list_its_own_methods_and_the_study_its_control(tmp_path):
    """A setting's ``methods`` are of the study's (its jobs: those only); ``control`` names a setting."""

    def study(settings, **changes):
        data = {"study": "s", "task": "nav", "episodes": 5, "seeds": 1, "methods": ["bresa", "baseline"]}
        (tmp_path / "s.yaml").write_text(yaml.safe_dump({**data, "settings": settings, **changes}))
        return load_study(tmp_path / "s.yaml")

    both, own = {"name": "both", "set": []}, {"name": "own", "set": ["agent.gamma_safe=0.5"], "methods": ["bresa"]}
    s = study([both, own], control="both")
    assert [s.methods_of(x) for x in s.settings] == [("bresa", "baseline"), ("bresa",)]
    assert set(s.runs) == {("both", "bresa"), ("both", "baseline"), ("own", "bresa")} and s.control == "both"
    written = s.to_dict()
    assert written["control"] == "both" and written["settings"][1]["methods"] == ["bresa"]
    assert "methods" not in written["settings"][0] and "control" not in study([both]).to_dict()
    # the record read back (the export's and the report's one rule): the study's own methods_of
    assert [[record_trains(written, x.name, m) for m in s.methods] for x in s.settings] == [
        [m in s.methods_of(x) for m in s.methods] for x in s.settings
    ]
    assert record_trains(written, "gone", "baseline") and record_trains({}, "own", "baseline")  # (not named: any)
    for settings, changes, message in [
        ([{**own, "methods": ["ddpg"]}], {}, r"settings\[0\].methods: unknown method 'ddpg'"),
        ([{**own, "methods": []}], {}, r"settings\[0\].methods must list methods"),
        ([own], {"methods": ["baseline"]}, r"settings\[0\].methods \['bresa'\] must be of the study's \['baseline'\]"),
        ([both, own], {"control": "paper"}, "control 'paper' is none of the study's settings"),
    ]:
        with pytest.raises(ConfigError, match=message):
            study(settings, **changes)
