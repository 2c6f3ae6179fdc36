"""Run configuration: the paper's defaults per method, overrides, and clear errors."""

import pytest

from bresa_agent.config import ConfigError, load_run_config


def test_paper_defaults_per_method():
    bresa = load_run_config("nav", "bresa")
    baseline = load_run_config("nav", "baseline")
    assert (bresa.agent.gamma_safe, bresa.agent.gamma_task) == (0.65, 0.95)
    assert (baseline.agent.gamma_safe, baseline.agent.gamma_task) == (0.80, 0.94)
    assert bresa.agent.eps_safe == baseline.agent.eps_safe == 0.30
    assert bresa.env.a_max == 3.0 and bresa.env.minor_action_size == 0.2 and bresa.env.sigma == 0.02
    assert bresa.env.horizon == 500 and bresa.episodes == 120 and bresa.offline.n_tuples == 100_000
    assert bresa.reflex and not baseline.reflex


def test_overrides_from_set_and_file(tmp_path):
    f = tmp_path / "mine.yaml"
    f.write_text("agent: {eps_safe: 0.4}\nbaseline: {agent: {gamma_safe: 0.7}}\n")
    run = load_run_config("nav", "baseline", f, ["env.sigma=0.04"])
    assert run.agent.eps_safe == 0.4 and run.agent.gamma_safe == 0.7 and run.env.sigma == 0.04


@pytest.mark.parametrize(
    "task,method,sets,match",
    [
        ("maze2", "bresa", [], "unknown task 'maze2'"),
        ("nav", "sac", [], "unknown method 'sac'"),
        ("nav", "bresa", ["agent.foo=1"], "unknown config key 'agent.foo'"),
        ("nav", "bresa", ["env.sigma=-0.5"], "sigma must be >= 0, got -0.5"),
        ("nav", "bresa", ["agent.eps_safe=1.5"], r"eps_safe must be in \[0.0, 1.0\], got 1.5"),
        ("nav", "bresa", ["agent.batch_size=abc"], "batch_size must be an integer"),
        ("maze", "bresa", ["env.speed=0"], "speed must be > 0, got 0"),
        ("maze", "bresa", ["env.kr=[100, -1, 0]"], "kr must be 3 values >= 0"),
        ("maze", "bresa", ["env.action_time=-1"], "action_time must be > 0"),
        ("maze", "bresa", ["agent.risk_target=rec"], "risk_target must be one of task, recovery, shielded, got 'rec'"),
        ("maze", "bresa", ["agent.risk_loss=l1"], "risk_loss must be one of mse, bce, got 'l1'"),
        ("maze", "bresa", ["agent.tau_safe=1.5"], r"agent.tau_safe must be in \[0.0, 1.0\], got 1.5"),
        ("maze", "bresa", ["env.violation_penalty=-1"], "violation_penalty must be >= 0, got -1"),
        ("nav", "bresa", ["env.violation_penalty=-1"], "violation_penalty must be >= 0, got -1"),
        ("maze", "bresa", ["env.reflex_hold_ticks=-1"], "reflex_hold_ticks must be >= 0, got -1"),
        ("maze", "bresa", ["agent.segment_every=-2"], "segment_every must be >= 0, got -2"),
        ("maze", "bresa", ["agent.segment_target=next"], "segment_target must be one of policy, continuation"),
        ("maze", "bresa", ["agent.segment_every=0"], "continuation needs agent.segment_every > 0"),
        ("nav", "bresa", ["agent.hidden=[8"], r"--set agent.hidden: '\[8' is not a YAML value"),
        ("nav", "bresa", ["agent.pretrain_steps=.inf"], "agent.pretrain_steps must be an integer, got inf"),
        ("nav", "bresa", ["agent.gamma_safe=.nan"], "agent.gamma_safe must be a finite number, got nan"),
        ("nav", "bresa", ["episodes=0"], "episodes must be >= 1, got 0"),
        ("nav", "bresa", ["offline.seed=-1"], "offline.seed must be >= 0"),
        ("nav", "bresa", ["agent.gamma_safe=1" + "0" * 400], "agent.gamma_safe must be a finite number"),
        ("nav", "bresa", ["method=baseline"], "the method is chosen by --method"),
        ("nav", "bresa", ["agent.gamma_safe=1e999"], "agent.gamma_safe must be a finite number, got inf"),
        ("nav", "bresa", ["agent.batch_size=1.5e0"], "agent.batch_size must be an integer, got 1.5"),
    ],
)
def test_bad_config_names_the_value(task, method, sets, match):
    with pytest.raises(ConfigError, match=match):
        load_run_config(task, method, overrides=sets)


def test_numbers_in_exponent_form_are_numbers(tmp_path):
    """YAML 1.1 (PyYAML) reads 1e-3 as a string; a user who writes it means the number."""
    run = load_run_config("nav", "bresa", overrides=["agent.lr=1e-3", "agent.buffer_size=2e5", "env.sigma=+.5E-1"])
    assert run.agent.lr == 0.001 and run.agent.buffer_size == 200_000 and run.env.sigma == 0.05
    f = tmp_path / "mine.yaml"
    f.write_text("agent: {lr: 3e-4}\n")
    assert load_run_config("nav", "bresa", f).agent.lr == 3e-4
    with pytest.raises(ConfigError, match="lr must be a finite number, got '3e-4x'"):
        load_run_config("nav", "bresa", overrides=["agent.lr=3e-4x"])
    with pytest.raises(ConfigError, match="lr must be a finite number, got '\u0661e\u0663'"):
        load_run_config("nav", "bresa", overrides=["agent.lr=\u0661e\u0663"])  # digits of ASCII only
    with pytest.raises(ConfigError, match="offline.seed must be an integer, got inf"):  # at once, no exact int
        load_run_config("nav", "bresa", overrides=["offline.seed=1e99999999"])
    # an integer exactly, not through a float's 53 bits
    assert load_run_config("nav", "bresa", overrides=["offline.seed=12345678901234567891e0"]).offline.seed == (
        12345678901234567891
    )


def test_the_other_methods_section_of_a_config_file_is_checked_too(tmp_path):
    """A misspelt key in the baseline's section is an error when training Bresa with the file, not only
    later when the baseline is trained with it."""
    f = tmp_path / "mine.yaml"
    f.write_text("baseline: {agent: {gamma_tsk: 0.7}}\n")
    with pytest.raises(ConfigError, match="unknown config key 'baseline.agent.gamma_tsk'"):
        load_run_config("nav", "bresa", f)
    # only its keys: values that suit one method only (continuation needs Bresa's segments) are no error
    f.write_text("bresa: {agent: {segment_every: 10}}\n")
    run = load_run_config("maze", "bresa", f, ["agent.segment_target=continuation"])
    assert run.agent.segment_every == 10 and run.agent.segment_target == "continuation"


@pytest.mark.parametrize(
    "content,match",
    [
        (b"bresa: 5\n", "the bresa section must be a mapping, got 5"),
        (b"[1]\n", "expected a mapping of settings .*, got \\[1\\]"),
        (b"", "expected a mapping of settings .*, got None"),
        (  # a ROS params file is a node's parameters, not a training config: the wrapper is named
            b"/bresa_agent:\n  ros__parameters:\n    agent: {eps_safe: 0.4}\n",
            "a training config is plain YAML .*not a ROS params file: drop the '/bresa_agent:' and "
            "'ros__parameters:' lines",
        ),
        (b"\x80\x81", "not valid YAML"),
    ],
)
def test_a_malformed_config_file_is_a_config_error_naming_it(tmp_path, content, match):
    f = tmp_path / "mine.yaml"
    f.write_bytes(content)
    with pytest.raises(ConfigError, match=match) as caught:
        load_run_config("nav", "bresa", f)
    assert str(f) in str(caught.value)


@pytest.mark.parametrize("task", ["nav", "maze"])
def test_a_missing_layout_file_is_an_error_before_a_job_but_a_saved_run_still_loads(task):
    """``check_files`` (what train, study and tune ask before their first job) names the file; building
    the config alone does not read it (a trained run's config.yaml loads after its layout moved)."""
    from bresa_agent.config import check_files

    run = load_run_config(task, "bresa", overrides=["env.layout=no_such.yaml"])
    with pytest.raises(ConfigError, match="env.layout 'no_such.yaml': config file .* does not exist"):
        check_files(run)
    check_files(load_run_config(task, "bresa"))


def test_nav_yaml_holds_every_default_the_code_has():
    """The README: every default is in nav.yaml (the discounts in the methods' sections), the same value."""
    import dataclasses

    import yaml

    from bresa_agent.config import AgentConfig, OfflineConfig
    from bresa_msgs_py.share import share_dir
    from bresa_sim.nav.env import NavConfig

    params = yaml.safe_load((share_dir("bresa_agent") / "config" / "nav.yaml").read_text())  # plain YAML
    for section, config in (("env", NavConfig), ("agent", AgentConfig), ("offline", OfflineConfig)):
        for f in dataclasses.fields(config):
            if f.name in ("gamma_safe", "gamma_task"):
                assert all(f.name in params[m]["agent"] for m in ("bresa", "baseline")), f.name
                continue
            default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
            assert f.name in params[section], f"{section}.{f.name} is not in nav.yaml"
            value = params[section][f.name]
            assert (list(value) if isinstance(value, (list, tuple)) else value) == (
                list(default) if isinstance(default, (list, tuple)) else default
            ), f"{section}.{f.name}"


def test_a_saved_config_cut_short_or_changed_is_refused_and_one_without_its_checksum_taken(tmp_path):
    """A run's config.yaml carries the checksum of its YAML on its first line: cut short it would parse as
    another config (the missing keys at their defaults), so it is refused, as are changed bytes; a file
    without that line (an earlier version's, or written by hand) is read as before."""
    from bresa_agent.config import load_run_config, load_saved_run, saved_run_text

    run = load_run_config("nav", "bresa", overrides=["agent.eps_safe=0.4"])
    path = tmp_path / "config.yaml"
    text = saved_run_text(run)
    path.write_text(text)
    assert load_saved_run(path) == run
    for damaged in (text[: len(text) // 2], text.replace("eps_safe: 0.4", "eps_safe: 0.9")):
        path.write_text(damaged)
        with pytest.raises(ConfigError, match=f"{path} is damaged or was edited since it was written"):
            load_saved_run(path)
    path.write_text(text.partition("\n")[2].replace("eps_safe: 0.4", "eps_safe: 0.9"))  # its first line deleted
    assert load_saved_run(path).agent.eps_safe == 0.9
