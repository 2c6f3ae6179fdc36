"""Studies and reports: the same numbers on the process pool and on Ray, resume, retry of a failing job and
of the jobs of a worker that died, Ctrl-C, the report's figures and tables, and bad input rejected before
anything runs (a study in parts: ``test_study_subsets``; tuning: ``test_tune``; the shipped configs:
``test_study_config``)."""

import json
import shutil
import socket

import pytest
import yaml

from bresa_agent.cli import main as bresa
from bresa_agent.config import load_run_config, run_config_from_dict
from bresa_agent.experiments.report_groups import improvement
from bresa_agent.experiments.study import main as study_main
from bresa_agent.training.run_records import cumulative, ratio

from agent_test_helpers import STUDY_BASE as BASE
from agent_test_helpers import interrupt_when, write_study
from agent_test_helpers import read_json as read


def without_wall(summary):
    return [{k: v for k, v in r.items() if "wall" not in k} for r in summary["runs"]]


GROUPS = [f"sigma_{s}/{m}" for s in ("0.02", "0.08") for m in ("bresa", "baseline")]


@pytest.fixture(scope="module")
def pool_study(tmp_path_factory):
    base = tmp_path_factory.mktemp("pool")
    cfg = write_study(base / "tiny.yaml")
    assert study_main([str(cfg), "--out", str(base / "out"), "--workers", "2", "--quiet"]) == 0
    return cfg, base / "out"


def test_layout_and_identical_results_on_the_pool_and_on_ray(pool_study, tmp_path):
    import subprocess
    import sys

    from ray_test_helpers import private_network  # (its Ray on loopback: test_ray_loopback)

    cfg, pool = pool_study
    ray_study = subprocess.run(
        private_network(
            [
                sys.executable,
                "-m",
                "bresa_agent.cli",
                "study",
                str(cfg),
                "--out",
                str(tmp_path / "ray"),
                "--ray",
                "local",
                "--workers",
                "2",
                "--quiet",
            ]
        ),
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    assert ray_study.returncode == 0, ray_study.stderr[-3000:]
    assert read(tmp_path / "ray/study.json")["backend"] == "ray"
    assert read(pool / "study.json")["backend"] == "process pool"
    returns = set()
    for group in GROUPS:
        a, b = read(pool / group / "summary.json"), read(tmp_path / "ray" / group / "summary.json")
        assert [r["seed"] for r in a["runs"]] == [0, 1] and all(r["episodes"] == 2 for r in a["runs"])
        assert all(r["job_wall_s"] >= r["wall_s"] > 0 for r in a["runs"])
        assert without_wall(a) == without_wall(b)
        for seed in (0, 1):
            csv_a = (pool / group / f"seed_{seed}/episodes.csv").read_text()
            assert csv_a == (tmp_path / "ray" / group / f"seed_{seed}/episodes.csv").read_text()
            returns |= {line.split(",")[1] for line in csv_a.splitlines()[1:]}
            assert (pool / group / f"seed_{seed}/checkpoint.pt").is_file()
        assert load_run_config(
            "nav", a["method"], overrides=[*BASE, f"env.sigma={group[6:10]}"], episodes=2
        ) == run_config_from_dict(yaml.safe_load((pool / group / "config.yaml").read_text()))
    assert len(returns) > 4  # the seeds and settings really differ, so equality says something
    for s in ("0.02", "0.08"):
        assert read(pool / f"sigma_{s}/bresa/evaluate.json") == read(tmp_path / f"ray/sigma_{s}/bresa/evaluate.json")
        assert not (pool / f"sigma_{s}/baseline/evaluate.json").exists()
    assert bresa(["compare", str(pool / "sigma_0.02/bresa"), str(pool / "sigma_0.02/baseline")]) == 0


def test_resume_skips_finished_jobs_and_reruns_a_missing_one(pool_study, tmp_path):
    cfg, pool = pool_study
    out = tmp_path / "copy"
    shutil.copytree(pool, out)
    stamps = {p: p.stat().st_mtime_ns for p in out.glob("*/*/seed_*/*") if p.is_file()}
    assert study_main([str(cfg), "--out", str(out), "--quiet"]) == 0
    record = read(out / "study.json")
    assert (record["ran"], record["skipped"]) == (0, 10)
    assert stamps == {p: p.stat().st_mtime_ns for p in stamps}
    # a job whose summary row is missing (interrupted after its last checkpoint) resumes from its checkpoint
    summary = read(out / "sigma_0.08/baseline/summary.json")
    summary["runs"] = summary["runs"][:1]
    (out / "sigma_0.08/baseline/summary.json").write_text(json.dumps(summary))
    assert study_main([str(cfg), "--out", str(out), "--quiet"]) == 0
    record = read(out / "study.json")
    assert (record["ran"], record["skipped"]) == (1, 9)
    assert [j["job"] for j in record["jobs"] if j["status"] == "done"] == ["sigma_0.08/baseline/seed_1"]
    assert without_wall(read(out / "sigma_0.08/baseline/summary.json")) == without_wall(
        read(pool / "sigma_0.08/baseline/summary.json")
    )
    assert stamps == {p: p.stat().st_mtime_ns for p in stamps}  # no episode was trained again


def test_a_failing_job_is_retried_once_and_the_others_finish(tmp_path, capsys):
    """A job that raises as it runs (a file stands where its seed directory goes); the bar ends on stderr."""
    cfg = write_study(
        tmp_path / "broken.yaml",
        methods=["baseline"],
        seeds=[0],
        sweep=None,
        model_test=None,
        settings=[{"name": "ok", "set": []}, {"name": "broken", "set": ["env.sigma=0.03"]}],
    )
    (tmp_path / "out/broken/baseline").mkdir(parents=True)
    (tmp_path / "out/broken/baseline/seed_0").write_text("not a directory")
    assert study_main([str(cfg), "--out", str(tmp_path / "out"), "--workers", "2"]) == 1
    err = capsys.readouterr().err
    bar_end = err.split("\n  broken/baseline/seed_0")[0].split("\r")[-1]  # the bar's last state, then the report
    assert "2/2" in bar_end and bar_end.endswith("done=1, running=0, failed=1, retried=1, skipped=0]"), bar_end
    assert "broken/baseline/seed_0 failed (attempt 1 of 2), retrying" in err
    assert "broken/baseline/seed_0 failed 2 times" in err and "seed_0" in err.split("failed 2 times")[1]
    jobs = {j["job"]: j for j in read(tmp_path / "out/study.json")["jobs"]}
    assert jobs["broken/baseline/seed_0"]["status"] == "failed" and jobs["broken/baseline/seed_0"]["attempts"] == 2
    assert jobs["ok/baseline/seed_0"]["status"] == "done" and jobs["ok/baseline/seed_0"]["attempts"] == 1
    assert read(tmp_path / "out/ok/baseline/summary.json")["runs"][0]["episodes"] == 2
    assert "0" in read(tmp_path / "out/broken/baseline/summary.json")["failed"]


def test_report_renders_figures_and_the_paper_tables(pool_study, capsys, tmp_path):
    _, pool = pool_study
    assert bresa(["report", str(pool)]) == 0
    md = (pool / "report.md").read_text()
    for figure in (
        "fig5_sigma_0.02.png",
        "fig5_sigma_0.08.png",
        "fig6_ratio.png",
        "fig8_sigma_0.02.png",
        "fig8_sigma_0.08.png",
    ):
        assert f"(figures/{figure})" in md and (pool / "figures" / figure).stat().st_size > 10_000
    assert "## Model test (Table I)" in md and "| 200 | 196 | 2 | 98 | 98% |" in md
    assert "## Our numbers beside the paper's" in md and "| 61.75 | 1.08 | 57.18 |" in md
    assert "+292% (Sec. IV-C.2)" in md and "+656% (Sec. IV-C.2)" in md
    b, base = (read(pool / f"sigma_0.02/{m}/summary.json") for m in ("bresa", "baseline"))
    ours = [ratio(s["mean_successes"], s["mean_violations"]) for s in (b, base)]
    assert f"| sigma_0.02 | {ours[0]:.2f} | {ours[1]:.2f} |" in md
    assert improvement(3.0, 1.0) == pytest.approx(200.0) and improvement(1.0, 0.0) is None
    assert bresa(["report", str(pool / "nothing_here")]) == 2
    assert "Partial study" not in md
    # compute: the seeds' decisions and pretraining steps from their files, the floor at the peak rate
    import yaml

    assert "## Compute: where the training time went" in md
    run = pool / "sigma_0.02/bresa"
    agent_cfg = yaml.safe_load((run / "config.yaml").read_text())["agent"]
    seed_decisions = [
        sum(int(r.split(",")[4]) for r in (d / "episodes.csv").read_text().splitlines()[1:])
        for d in sorted(run.glob("seed_*"))
    ]
    updates = sum(max(0, n - agent_cfg["learning_starts"]) for n in seed_decisions)
    compute = md.split("## Compute: where the training time went")[1].split("## ")[0]
    (row,) = [line for line in compute.splitlines() if line.startswith("| sigma_0.02 | bresa | 2 | ")]
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[3:6] == [str(sum(seed_decisions)), str(updates), str(agent_cfg["pretrain_steps"] * 2)]
    assert 0 < updates < sum(seed_decisions)  # the first learning_starts decisions of each seed update nothing
    assert float(cells[6]) > 0 and float(cells[7]) > 0  # TFLOP, floor s
    wall, parts = float(cells[8]), [float(c) for c in cells[9:13]]  # offline data, pretraining, updates, rest
    runs = read(run / "summary.json")["runs"]
    for got, key in zip(parts, ("offline_wall_s", "pretrain_wall_s", "update_wall_s")):  # the seeds' own timings
        assert got == pytest.approx(sum(r[key] for r in runs), rel=0.01, abs=0.01)
    assert wall == pytest.approx(sum(r["wall_s"] for r in runs), rel=0.01) and parts[3] >= 0
    assert float(cells[13].rstrip("x")) == pytest.approx(wall / float(cells[7]), rel=0.02)
    assert cells[14] == agent_cfg["sac_update"] == "autograd" and len(cells) == 15
    # a group whose config.yaml does not load: a row of as many cells that says why
    import shutil

    from bresa_agent.experiments.report_compute import compute_rows
    from bresa_agent.experiments.report_groups import Group

    broken = tmp_path / "broken"
    shutil.copytree(run, broken)
    (broken / "config.yaml").write_text("agent: [")
    (row,) = compute_rows([Group("s", "bresa", broken, read(broken / "summary.json"), False)], 100.0)
    assert len(row) == 15 and row[4].startswith("config.yaml: ")


def test_report_of_a_partial_study_says_so_and_compares_only_finished_groups(pool_study, tmp_path):
    _, pool = pool_study
    out = tmp_path / "partial"
    shutil.copytree(pool, out)
    summary = read(out / "sigma_0.08/baseline/summary.json")  # as while its jobs still run
    summary.update(runs=[], mean_successes=0.0, mean_violations=0.0)
    (out / "sigma_0.08/baseline/summary.json").write_text(json.dumps(summary))
    assert bresa(["report", str(out)]) == 0
    md = (out / "report.md").read_text()
    assert "**Partial study**" in md and "sigma_0.08/baseline 0" in md and "sigma_0.02/bresa 2" in md
    assert "| sigma_0.08 | baseline | 0 | - | - | - | - |" in md
    assert "| sigma_0.08 | " not in md.split("Improvement of Bresa")[1].split("##")[0]  # nothing to compare
    # a seed still training (its episode table shorter) is not in the curves: only the summary's seeds are
    seed_1 = out / "sigma_0.02/bresa/seed_1"
    full = cumulative(seed_1.parent, "success")
    summary = read(seed_1.parent / "summary.json")
    summary.update(runs=[r for r in summary["runs"] if r["seed"] != 1])
    (seed_1.parent / "summary.json").write_text(json.dumps(summary))
    (seed_1 / "episodes.csv").write_text("".join((seed_1 / "episodes.csv").read_text().splitlines(True)[:2]))
    assert cumulative(seed_1.parent, "success").shape == (full.shape[0] - 1, full.shape[1])
    # a finished seed whose table was emptied (header only, or no bytes): left out of the curves, no crash
    seed_0 = out / "sigma_0.02/bresa/seed_0"
    (seed_0 / "episodes.csv").write_text((seed_0 / "episodes.csv").read_text().splitlines(True)[0])
    (out / "sigma_0.08/bresa/seed_0/episodes.csv").write_text("")
    assert bresa(["report", str(out)]) == 0
    with pytest.raises(FileNotFoundError, match="no seed_.*episodes.csv with episodes"):
        cumulative(seed_0.parent, "success")  # seed 1 left the summary above, seed 0 has no rows


def test_a_worker_that_dies_fails_its_jobs_attempt_and_a_fresh_pool_retries_them(tmp_path):
    """SIGKILL to a pool worker (as the kernel's OOM killer sends): every job in the pool ends with it, each
    counts a failed attempt, and a fresh pool runs them again from their checkpoints; the study finishes."""
    import os
    import signal
    import subprocess
    import sys
    import time

    from agent_test_helpers import wait_until

    cfg = write_study(
        tmp_path / "long.yaml",
        episodes=40,
        seeds=1,
        sweep=None,
        model_test=None,
        set=[*BASE, "checkpoint_every=1"],
        settings=[{"name": "default", "set": []}],
    )
    out = tmp_path / "out"
    with open(tmp_path / "stderr.txt", "w") as stderr:
        proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "bresa_agent.cli",
                "study",
                str(cfg),
                "--out",
                str(out),
                "--workers",
                "2",
                "--quiet",
            ],
            stdout=subprocess.DEVNULL,
            stderr=stderr,
        )
        try:
            wait_until(lambda: len(_csv_rows(out / "default/bresa/seed_0/episodes.csv")) >= 2, 240, "two episodes")
            children = subprocess.run(["pgrep", "-P", str(proc.pid)], capture_output=True, text=True).stdout.split()
            workers = [
                int(c)
                for c in children
                if "spawn_main" in open(f"/proc/{c}/cmdline").read()
                and "resource_tracker" not in open(f"/proc/{c}/cmdline").read()
            ]
            assert workers, children
            os.kill(workers[0], signal.SIGKILL)
            assert proc.wait(timeout=400) == 0, (tmp_path / "stderr.txt").read_text()[-3000:]
        finally:
            if proc.poll() is None:
                proc.kill()
            time.sleep(0.1)
    err = (tmp_path / "stderr.txt").read_text()
    assert "its worker process died" in err and "retrying" in err and "Traceback" not in err, err
    jobs = {j["job"]: j for j in read(out / "study.json")["jobs"]}
    assert {k: j["status"] for k, j in jobs.items()} == {
        "default/bresa/seed_0": "done",
        "default/baseline/seed_0": "done",
    }
    assert max(j["attempts"] for j in jobs.values()) == 2
    for method in ("bresa", "baseline"):
        assert read(out / "default" / method / "summary.json")["runs"][0]["episodes"] == 40


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize(
    "changes, extra, message",
    [
        ({"task": "cave"}, [], "unknown task 'cave'"),
        ({"methods": ["bresa", "ppo"]}, [], "unknown method 'ppo'"),
        ({"set": [*BASE, "agent.no_such_knob=1"]}, [], "unknown config key 'agent.no_such_knob'"),
        ({"sweep": {"key": "env.sigma", "values": [0.02, -0.5]}}, [], "sigma must be >= 0"),
        ({"sweep": {"key": "agent.gamma_safe", "values": [0.65, 1.2]}}, [], "gamma_safe must be in (0, 1)"),
        ({}, ["--ray", "127.0.0.1:PORT"], "cannot reach 127.0.0.1"),
        ({}, ["--workers", "0"], "--workers must be >= 1"),
        ({"set": [*BASE, "agent.hidden=[8"]}, [], "--set agent.hidden: '[8' is not a YAML value"),
        ({"set": [*BASE, "agent.batch_size=.nan"]}, [], "agent.batch_size must be an integer, got nan"),
        ({"set": [*BASE, "env.a_max=.inf"]}, [], "env.a_max must be a finite number, got inf"),
        ({"set": [*BASE, "offline.seed=-1"]}, [], "offline.seed must be >= 0"),
        ({"set": [*BASE, "env.layout=no_such_layout.yaml"]}, [], "layout 'no_such_layout.yaml'"),
        ({"set": [*BASE, "method=baseline"]}, [], "the method is chosen by --method"),
        ({"sweep": None, "settings": []}, [], "settings must be a non-empty list"),
    ],
)
def test_bad_input_exits_2_and_writes_nothing(tmp_path, capsys, changes, extra, message):
    cfg = write_study(tmp_path / "bad.yaml", **changes)
    extra = [a.replace("PORT", str(_free_port())) for a in extra]
    assert bresa(["study", str(cfg), "--out", str(tmp_path / "out"), *extra]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_a_port_that_answers_but_is_not_ray_exits_2(tmp_path, capsys, monkeypatch):
    """A web server, or a listener that never answers, at --ray: exit 2 naming it (ray.init there waits for
    ever), before any job and with nothing written."""
    import http.server
    import threading

    web = http.server.ThreadingHTTPServer(("127.0.0.1", 0), http.server.SimpleHTTPRequestHandler)
    threading.Thread(target=web.serve_forever, daemon=True).start()
    silent = socket.socket()  # the kernel completes a connect to its backlog; nothing reads or writes
    silent.bind(("127.0.0.1", 0))
    silent.listen()
    cfg = write_study(tmp_path / "bad.yaml")
    try:
        for port, message in (
            (web.server_address[1], "answers, but not as a Ray GCS or Ray Client server does"),
            (silent.getsockname()[1], "accepts but does not answer as Ray does"),
        ):
            assert bresa(["study", str(cfg), "--out", str(tmp_path / "out"), "--ray", f"127.0.0.1:{port}"]) == 2
            assert message in capsys.readouterr().err
            assert not (tmp_path / "out").exists()
        from bresa_agent.training.jobs import _check_reachable

        monkeypatch.setenv("RAY_USE_TLS", "1")  # Ray's TLS handshake comes first: only the connect is checked
        _check_reachable(f"127.0.0.1:{web.server_address[1]}")
    finally:
        web.shutdown()
        silent.close()


def test_a_study_dir_with_another_config_and_unknown_names_are_rejected(pool_study, tmp_path, capsys):
    cfg, pool = pool_study
    before = {p: p.stat().st_mtime_ns for p in pool.rglob("*") if p.is_file()}
    other = write_study(tmp_path / "other.yaml", episodes=3)
    assert study_main([str(other), "--out", str(pool)]) == 2
    assert "another config" in capsys.readouterr().err
    assert before == {p: p.stat().st_mtime_ns for p in pool.rglob("*") if p.is_file()}
    assert study_main(["no_such_study", "--out", str(tmp_path / "x")]) == 2
    assert "nav_main" in capsys.readouterr().err and not (tmp_path / "x").exists()
    renamed = write_study(tmp_path / "renamed.yaml", study="another")  # another study into this one's --out
    assert study_main([str(renamed), "--out", str(pool)]) == 2
    assert f"{pool} holds study 'tiny', not 'another'; choose another --out" in capsys.readouterr().err
    (tmp_path / "a_file").write_text("")
    assert study_main([str(cfg), "--out", str(tmp_path / "a_file")]) == 2
    assert "is a file, not a study directory" in capsys.readouterr().err
    assert before == {p: p.stat().st_mtime_ns for p in pool.rglob("*") if p.is_file()}


def test_episodes_written_counts_the_rows_of_a_running_job(tmp_path):
    from bresa_agent.experiments.study_runner import episodes_written
    from bresa_agent.training.jobs import Job

    job = Job("train", "default", "bresa", 3, None, str(tmp_path))
    assert episodes_written(job) == 0  # not started
    (tmp_path / "seed_3").mkdir()
    (tmp_path / "seed_3" / "episodes.csv").write_text("episode,return\n")
    assert episodes_written(job) == 0  # the header only
    (tmp_path / "seed_3" / "episodes.csv").write_text("episode,return\n1,0.5\n2,0.7\n")
    assert episodes_written(job) == 2


def _csv_rows(path):
    import csv

    if not path.is_file():
        return []
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.mark.parametrize(
    "backend, whole_group",
    [("pool", False), ("pool", True), ("ray", False)],
    ids=["sigint_to_the_command", "ctrl_c_to_the_group", "ray_sigint_to_the_command"],
)
def test_ctrl_c_stops_the_running_jobs_at_their_checkpoint_and_the_rerun_resumes_them(tmp_path, backend, whole_group):
    import sys

    import torch

    cfg = write_study(
        tmp_path / "long.yaml",
        episodes=400,
        seeds=2,
        sweep=None,
        set=[*BASE, "checkpoint_every=1"],
        settings=[{"name": "default", "set": []}],
    )
    out = tmp_path / "out"
    running = [out / "default" / m / "seed_0" for m in ("bresa", "baseline")]  # seed-major: seed 0 first
    cmd = [sys.executable, "-m", "bresa_agent.cli", "study", str(cfg), "--out", str(out), "--workers", "2", "--quiet"]
    if backend == "ray":
        from ray_test_helpers import private_network  # (its Ray on loopback: test_ray_loopback)

        cmd = private_network([*cmd, "--ray", "local"])

    def interrupted_run(at_least):
        """Run the study until each running job has ``at_least`` episodes, then Ctrl-C it; its stderr."""
        code, err = interrupt_when(
            cmd,
            lambda: all(len(_csv_rows(d / "episodes.csv")) >= at_least for d in running),
            whole_group,
            tmp_path / "stderr.txt",
        )
        assert code == 130, err
        return err

    err = interrupted_run(3)
    assert "interrupted: 2 running jobs stopped at their last checkpoint, 2 not started" in err
    assert "the same command resumes the study" in err
    assert "Traceback" not in err, err
    record = read(out / "study.json")
    assert record["interrupted"] is True and record["not_started"] == 2
    assert {j["job"]: j["status"] for j in record["jobs"]} == {
        "default/bresa/seed_0": "interrupted",
        "default/baseline/seed_0": "interrupted",
    }  # seed 1: not started
    for method in ("bresa", "baseline"):
        assert read(out / "default" / method / "summary.json")["runs"] == []
    kept = [torch.load(d / "checkpoint.pt", weights_only=False)["rows"] for d in running]
    assert all(len(rows) >= 2 for rows in kept)  # a checkpoint follows its episode's row in episodes.csv
    if whole_group:
        return
    # the rerun continues each job from its checkpoint: the episodes before it are not trained again
    interrupted_run(max(len(rows) for rows in kept) + 2)
    for d, rows in zip(running, kept):
        again = torch.load(d / "checkpoint.pt", weights_only=False)["rows"]
        assert len(again) > len(rows) and again[: len(rows)] == rows


def test_a_second_ctrl_c_stops_the_running_jobs_at_once(tmp_path):
    import sys

    import torch

    cfg = write_study(
        tmp_path / "long.yaml",
        episodes=400,
        seeds=2,
        sweep=None,
        set=[*BASE, "checkpoint_every=1"],
        settings=[{"name": "default", "set": []}],
    )
    out = tmp_path / "out"
    ckpt = [out / "default" / m / "seed_0" / "checkpoint.pt" for m in ("bresa", "baseline")]
    cmd = [sys.executable, "-m", "bresa_agent.cli", "study", str(cfg), "--out", str(out), "--workers", "2", "--quiet"]
    # to the command alone, before it interrupts its jobs itself (INTERRUPT_GRACE_S): they are running
    code, err = interrupt_when(cmd, lambda: all(p.is_file() for p in ckpt), False, tmp_path / "stderr.txt", times=2)
    assert code == 130, err
    assert "interrupted again: not waiting for the running jobs" in err
    assert "Traceback" not in err, err
    for p in ckpt:  # whole (written atomically): the rerun resumes from them
        assert len(torch.load(p, weights_only=False)["rows"]) >= 1
