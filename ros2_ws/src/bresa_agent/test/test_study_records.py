"""A study directory over several runs of the command: ``study.json`` keeps each run and every job's earlier
record, the report sums their wall time and leaves out settings the study file no longer has, the model
tests of settings left out by ``--settings`` wait, and damaged files are bad input (exit 2), not crashes."""

import json
import shutil

import yaml

from bresa_agent.cli import main as bresa

from agent_test_helpers import STUDY_BASE as BASE


def write(path, values):
    path.write_text(
        yaml.safe_dump(
            {
                "study": "records",
                "task": "nav",
                "episodes": 2,
                "seeds": [0],
                "methods": ["bresa"],
                "set": BASE,
                "sweep": {"key": "env.sigma", "values": values},
                "model_test": {"episodes": 1, "methods": ["bresa"]},
            }
        )
    )
    return str(path)


def test_a_study_run_again_keeps_its_records_and_waits_with_the_tests_it_was_not_asked_for(tmp_path, capsys):
    cfg, out = write(tmp_path / "records.yaml", [0.02, 0.08]), tmp_path / "out"
    study = ["study", cfg, "--out", str(out), "--workers", "2", "--quiet"]
    assert bresa(study) == 0
    first = json.loads((out / "study.json").read_text())
    assert [j["status"] for j in first["jobs"]] == ["done"] * 4 and len(first["invocations"]) == 1
    (out / "sigma_0.08/bresa/evaluate.json").unlink()
    assert bresa([*study, "--settings", "sigma_0.02"]) == 0  # sigma_0.08's model test waits for a run of it
    assert not (out / "sigma_0.08/bresa/evaluate.json").exists()
    second = json.loads((out / "study.json").read_text())
    assert [j["status"] for j in second["jobs"]] == ["skipped"] * 3  # 0.08's test: not this run's
    done = {j["job"]: j for j in first["jobs"]}
    for job in second["jobs"]:  # a skipped job keeps where and how long it ran
        assert (job["host"], job["job_wall_s"]) == (done[job["job"]]["host"], done[job["job"]]["job_wall_s"])
    assert bresa(study) == 0 and (out / "sigma_0.08/bresa/evaluate.json").is_file()
    third = json.loads((out / "study.json").read_text())
    assert [r["ran"] for r in third["invocations"]] == [4, 0, 1]
    assert third["wall_s_all"] == round(sum(r["wall_s"] for r in third["invocations"]), 2) > first["wall_s"]
    capsys.readouterr()
    assert bresa(["report", str(out)]) == 0
    md = (out / "report.md").read_text()
    assert f"Study wall time {third['wall_s_all']:.1f} s over 3 runs of the command" in md

    # the study file changed: a setting it no longer has is left out of the report, and said to be
    assert bresa(["study", write(tmp_path / "records.yaml", [0.02]), "--out", str(out), "--quiet"]) == 0
    assert bresa(["report", str(out)]) == 0
    md = (out / "report.md").read_text()
    assert "Not reported: `sigma_0.08`" in md and "| sigma_0.08 |" not in md and "| sigma_0.02 |" in md

    # damaged files: a clear error naming the file, exit 2, the file left as it was
    for path, text, message, command in [
        ("sigma_0.02/bresa/summary.json", "{not json", "summary.json cannot be read", study),
        ("sigma_0.02/bresa/config.yaml", "", "config.yaml is not a run's config", study),
        ("study.json", "[1, 2]", "study.json is not a study record", study),
        ("study.yaml", "[1]", "study.yaml is not a study's file", ["report", str(out)]),
    ]:
        damaged = tmp_path / "damaged"
        shutil.rmtree(damaged, ignore_errors=True)
        shutil.copytree(out, damaged)
        (damaged / path).write_text(text)
        capsys.readouterr()
        assert bresa([a.replace(str(out), str(damaged)) for a in command]) == 2, path
        assert message in capsys.readouterr().err and (damaged / path).read_text() == text


def test_a_study_whose_layout_file_was_edited_is_not_resumed(tmp_path, capsys):
    from bresa_msgs_py.share import share_dir

    layout = tmp_path / "layout.yaml"
    layout.write_text((share_dir("bresa_sim") / "config" / "nav_layout.yaml").read_text())
    cfg, out = write(tmp_path / "records.yaml", [0.02]), tmp_path / "out"
    study = ["study", cfg, "--out", str(out), "--quiet", "--set", f"env.layout={layout}"]
    assert bresa(study) == 0 and (out / "sigma_0.02/bresa/layout.json").is_file()
    layout.write_text(layout.read_text().replace("[90.0, 40.0]", "[80.0, 40.0]"))  # the goal moved, same path
    (out / "sigma_0.02/bresa/evaluate.json").unlink()  # a job to do
    capsys.readouterr()
    assert bresa(study) == 2
    assert f"the layout file {layout} or the scene has changed" in capsys.readouterr().err
    assert not (out / "sigma_0.02/bresa/evaluate.json").exists()


def test_a_study_run_before_sac_update_existed_is_rerun_with_the_update_it_was_trained_with(tmp_path, capsys):
    cfg, out = write(tmp_path / "records.yaml", [0.02]), tmp_path / "out"
    study = ["study", cfg, "--out", str(out), "--quiet"]
    assert bresa(study) == 0
    saved = out / "sigma_0.02/bresa/config.yaml"  # as a run made before the key was written
    config = yaml.safe_load(saved.read_text())
    del config["agent"]["sac_update"]
    saved.write_text(yaml.safe_dump(config, sort_keys=False))
    (out / "sigma_0.02/bresa/evaluate.json").unlink()  # a job to do
    capsys.readouterr()
    assert bresa([*study, "--set", "agent.sac_update=explicit"]) == 2  # set otherwise than the run has it
    err = capsys.readouterr().err
    assert "(in agent.sac_update); choose another --out, or --set them as the run has them" in err
    assert not (out / "sigma_0.02/bresa/evaluate.json").exists()
    assert bresa(study) == 0  # not set: the run's own, autograd
    assert yaml.safe_load(saved.read_text())["agent"]["sac_update"] == "autograd"
    assert (out / "sigma_0.02/bresa/evaluate.json").is_file()
