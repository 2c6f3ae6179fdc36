"""Issue 35, step 2's study: both methods on each arena candidate, the defaults but for the layout."""

import dataclasses
from pathlib import Path

import yaml

from bresa_agent.config import check_files, load_run_config
from bresa_agent.experiments.study_config import load_study


def test_the_arena_study_runs_each_candidate_on_the_defaults():
    study = load_study("nav_arena")
    assert (study.task, study.seeds, study.methods, study.episodes) == ("nav", (0, 1, 2, 3), ("bresa", "baseline"), 120)
    assert [s.name for s in study.settings] == ["bottleneck_a", "bottleneck_b", "bottleneck_c"]
    for setting in study.settings:
        for method in study.methods:
            run, default = study.runs[(setting.name, method)], load_run_config("nav", method)
            assert run.env.layout == f"nav_layout_{setting.name}.yaml"
            check_files(run)  # the layout loads
            assert dataclasses.replace(run, env=default.env) == default  # nothing else departs from the defaults
            assert dataclasses.replace(run.env, layout=default.env.layout) == default.env


ROOT = Path(__file__).resolve().parents[4]


def test_the_docs_and_the_study_file_state_the_rule_the_report_applies():
    from bresa_agent.experiments.arena_choice import ARENA_RULE

    assert ARENA_RULE in (ROOT / "docs" / "nav_results.md").read_text()  # the rule as fixed before the study
    comment = " ".join(
        line.lstrip("# ").strip()
        for line in (ROOT / "ros2_ws/src/bresa_agent/config/studies/nav_arena.yaml").read_text().splitlines()
        if line.startswith("#")
    )
    for part in ("every Bresa seed has a success", "more than half of the baseline's", "the most noise-driven"):
        assert part in comment


def test_the_demo_is_pinned_to_the_arena_its_results_were_trained_on():
    """A switch of the default arena (docs/nav_results.md, "Step 3") must not change `make demo` or the study
    that made results/demo: both name its layout, and it is the one results/demo's runs hold."""
    from bresa_agent.out_dir import layout_json

    demo = yaml.safe_load((ROOT / "ros2_ws/src/bresa_agent/config/nav_demo.yaml").read_text())
    study = load_study("demo")
    assert demo["env"]["layout"] == "nav_layout.yaml" and "env.layout=nav_layout.yaml" in study.base
    for method in ("bresa", "baseline"):
        held = ROOT / "results" / "demo" / "default" / method
        run = study.runs[("default", method)]
        assert run.env.layout == yaml.safe_load((held / "config.yaml").read_text())["env"]["layout"]
        assert layout_json(run) == (held / "layout.json").read_text()  # (what a resume checks)


def test_the_docs_probe_table_is_generated_from_the_committed_probes(tmp_path):
    from bresa_agent.experiments.report_probe import main as probe_table_main
    from bresa_agent.experiments.report_probe import update_probe_table

    doc, probes = ROOT / "docs" / "nav_results.md", ROOT / "results" / "nav_arena_probe"
    assert update_probe_table(doc, probes, check=True) is False  # run the command of the doc's block to mend it
    edited = tmp_path / "nav_results.md"
    edited.write_text(doc.read_text().replace("3 of 6000: 0.05", "4 of 6000: 0.05"))
    assert probe_table_main([str(probes), str(edited), "--check"]) == 1
    assert probe_table_main([str(probes), str(edited)]) == 0 and edited.read_text() == doc.read_text()


def test_a_committed_probe_is_what_the_probe_gives_now():
    import json

    from bresa_sim.nav.env import NavConfig
    from bresa_sim.nav.probe import probe_arena

    held = json.loads((ROOT / "results" / "nav_arena_probe" / "nav_layout_bottleneck_b_sigma0.08.json").read_text())
    now = probe_arena(NavConfig(layout="nav_layout_bottleneck_b.yaml", sigma=0.08))
    assert json.loads(json.dumps(now.as_dict())) == held
