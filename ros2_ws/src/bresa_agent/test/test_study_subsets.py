"""A study run in parts: ``--seeds``, ``--settings`` and ``--methods`` train a subset now and the rest (with the
model tests that wait for it) on a later run; a subset the study does not have is bad input (exit 2)."""

import json
import re

from bresa_agent.experiments.study import main as study_main

from agent_test_helpers import read_json as read
from agent_test_helpers import write_study


def test_seeds_trains_a_subset_now_and_the_rest_with_the_model_test_later(tmp_path, capsys):
    cfg = write_study(tmp_path / "tiny.yaml", sweep=None, settings=[{"name": "default", "set": []}])
    out = tmp_path / "out"
    assert study_main([str(cfg), "--out", str(out), "--workers", "2", "--quiet", "--seeds", "1"]) == 0
    assert (
        "2 training jobs of the other seeds, settings or methods (and their model tests) left"
        in capsys.readouterr().out
    )
    record = read(out / "study.json")
    assert record["deferred"] == 2 and {j["job"] for j in record["jobs"]} == {
        "default/bresa/seed_1",
        "default/baseline/seed_1",
    }  # no model test yet: seed 0 has not run
    assert [r["seed"] for r in read(out / "default" / "bresa" / "summary.json")["runs"]] == [1]
    assert not (out / "default" / "bresa" / "evaluate.json").exists()
    assert study_main([str(cfg), "--out", str(out), "--workers", "2", "--quiet"]) == 0
    lines = [line for line in capsys.readouterr().out.splitlines() if "default/bresa/seed_0" in line]
    assert len(lines) == 1 and re.search(r"s  \(offline \d+ s, pretrain \d+ s, update \d+ s\)$", lines[0]), lines
    record = read(out / "study.json")
    assert record["deferred"] == 0
    assert all(job["update_wall_s"] > 0 for job in record["jobs"] if job["status"] == "done" and "seed" in job["job"])
    assert {j["job"]: j["status"] for j in record["jobs"]} == {
        "default/bresa/seed_0": "done",
        "default/baseline/seed_0": "done",
        "default/bresa/seed_1": "skipped",
        "default/baseline/seed_1": "skipped",
        "default/bresa/model_test": "done",
    }
    assert [r["seed"] for r in read(out / "default" / "bresa" / "summary.json")["runs"]] == [0, 1]
    assert read(out / "default" / "bresa" / "evaluate.json")["runs"] == 2
    assert study_main([str(cfg), "--out", str(out), "--quiet", "--seeds", "0", "7"]) == 2
    assert "--seeds [0, 7]" in capsys.readouterr().err


def test_settings_trains_a_subset_of_the_sweep_now(tmp_path, capsys):
    cfg = write_study(tmp_path / "tiny.yaml", seeds=1, model_test=None)  # the sweep sigma_0.02, sigma_0.08
    out = tmp_path / "out"
    assert study_main([str(cfg), "--out", str(out), "--workers", "2", "--quiet", "--settings", "sigma_0.08"]) == 0
    record = read(out / "study.json")
    assert record["deferred"] == 2 and {j["job"] for j in record["jobs"]} == {
        "sigma_0.08/bresa/seed_0",
        "sigma_0.08/baseline/seed_0",
    }
    assert (
        not (out / "sigma_0.02" / "bresa" / "summary.json").exists()
        or not read(out / "sigma_0.02" / "bresa" / "summary.json")["runs"]
    )
    assert study_main([str(cfg), "--out", str(out), "--workers", "2", "--quiet"]) == 0  # the rest
    assert {j["job"]: j["status"] for j in read(out / "study.json")["jobs"]} == {
        "sigma_0.02/bresa/seed_0": "done",
        "sigma_0.02/baseline/seed_0": "done",
        "sigma_0.08/bresa/seed_0": "skipped",
        "sigma_0.08/baseline/seed_0": "skipped",
    }
    capsys.readouterr()
    assert study_main([str(cfg), "--out", str(out), "--quiet", "--settings", "sigma_0.5"]) == 2
    assert (
        "--settings ['sigma_0.5']: each once, and of the study's settings ['sigma_0.02', 'sigma_0.08']"
        in capsys.readouterr().err
    )


def test_methods_trains_one_method_now_and_its_model_test_waits_for_the_other_seeds(tmp_path, capsys):
    cfg = write_study(tmp_path / "tiny.yaml", sweep=None, settings=[{"name": "default", "set": []}])
    out = tmp_path / "out"
    assert study_main([str(cfg), "--out", str(out), "--workers", "2", "--quiet", "--methods", "baseline"]) == 0
    record = read(out / "study.json")
    assert record["deferred"] == 2 and {j["job"] for j in record["jobs"]} == {
        "default/baseline/seed_0",
        "default/baseline/seed_1",
    }
    assert not read(out / "default" / "bresa" / "summary.json")["runs"]
    assert study_main([str(cfg), "--out", str(out), "--workers", "2", "--quiet", "--methods", "bresa"]) == 0
    assert {j["job"]: j["status"] for j in read(out / "study.json")["jobs"]} == {
        "default/bresa/seed_0": "done",
        "default/bresa/seed_1": "done",
        "default/baseline/seed_0": "skipped",
        "default/baseline/seed_1": "skipped",
        "default/bresa/model_test": "done",
    }
    capsys.readouterr()
    assert study_main([str(cfg), "--out", str(out), "--quiet", "--methods", "bresa", "bresa"]) == 2
    assert "--methods ['bresa', 'bresa']: each once, and of the study's methods" in capsys.readouterr().err


def test_a_setting_trains_its_own_methods_and_each_job_keeps_its_commit(tmp_path, capsys):
    """A setting's ``methods`` (issue 32's audit): no job, folder, export or report group of another method,
    so a study whose settings are all trained reports complete; each finished job's record and summary row
    keep the commit of the code it ran at, and rows without one (written before) still report."""
    from bresa_agent.experiments.report import write_report
    from bresa_agent.experiments.results_export import code_version, export_study

    settings = [{"name": "both", "set": []}, {"name": "reflex", "set": ["agent.gamma_safe=0.5"], "methods": ["bresa"]}]
    cfg = write_study(tmp_path / "tiny.yaml", sweep=None, seeds=1, episodes=1, model_test=None, settings=settings)
    out = tmp_path / "out"
    assert study_main([str(cfg), "--out", str(out), "--workers", "1", "--quiet"]) == 0
    record = read(out / "study.json")
    assert {j["job"] for j in record["jobs"]} == {"both/bresa/seed_0", "both/baseline/seed_0", "reflex/bresa/seed_0"}
    assert not (out / "reflex" / "baseline").exists()
    commit = code_version()["commit"]
    assert commit and all(j["commit"] == commit and j["describe"] for j in record["jobs"])
    (row,) = read(out / "reflex" / "bresa" / "summary.json")["runs"]
    assert row["commit"] == commit and row["describe"] == record["code"]["describe"]
    # a run directory of a study run before the setting said so: its empty folder is neither exported ...
    (out / "reflex" / "baseline").mkdir()
    (out / "reflex" / "baseline" / "summary.json").write_text(
        json.dumps({"task": "nav", "method": "baseline", "episodes": 1, "runs": []})
    )
    results = tmp_path / "results"
    export_study(out, results)
    assert sorted(p.parent.relative_to(results).as_posix() for p in results.glob("*/*/summary.json")) == [
        "both/baseline",
        "both/bresa",
        "reflex/bresa",
    ]
    # ... nor reported (in the run directory itself), and rows without a commit report as before
    summary = read(results / "both" / "bresa" / "summary.json")
    for r in summary["runs"]:
        r.pop("commit"), r.pop("describe")
    (results / "both" / "bresa" / "summary.json").write_text(json.dumps(summary))
    for root in (out, results):
        md = write_report(root).read_text()
        assert "Partial study" not in md and "| reflex | baseline |" not in md and "| reflex | bresa | 1 |" in md
