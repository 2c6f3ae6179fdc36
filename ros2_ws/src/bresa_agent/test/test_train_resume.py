"""What a resume of ``bresa train`` refuses before it trains (exit 2, nothing written), and what it mends:
a damaged summary.json, an edited layout file, an --offline-dir or --out it cannot write, a finished
seed's damaged episodes.csv, and seeds an earlier call left unfinished."""

import csv
import json

import pytest

from bresa_agent.cli import main as bresa

from agent_test_helpers import nav_args


def test_a_resume_refuses_a_damaged_summary_and_an_edited_layout_before_training(tmp_path, capsys):
    from bresa_msgs_py.share import share_dir

    layout = tmp_path / "layout.yaml"
    layout.write_text((share_dir("bresa_sim") / "config" / "nav_layout.yaml").read_text())
    out = tmp_path / "run"
    args = nav_args(out, ("0",), 2, "--set", f"env.layout={layout}")
    assert bresa(args) == 0
    assert json.loads((out / "layout.json").read_text())["layout"]["goal"] == [90.0, 40.0]
    summary = (out / "summary.json").read_text()
    (out / "summary.json").write_text(summary[:30])  # truncated
    ckpt = (out / "seed_0" / "checkpoint.pt").stat().st_mtime_ns
    capsys.readouterr()
    assert bresa([*args, "--resume", "--episodes", "3"]) == 2
    assert f"{out / 'summary.json'} cannot be read" in capsys.readouterr().err
    assert (out / "seed_0" / "checkpoint.pt").stat().st_mtime_ns == ckpt  # nothing trained
    (out / "summary.json").write_text(summary)
    layout.write_text(layout.read_text().replace("[90.0, 40.0]", "[80.0, 40.0]"))  # the goal moved, same path
    assert bresa([*args, "--resume", "--episodes", "3"]) == 2
    assert f"the layout file {layout} or the scene has changed since the run in {out} began" in capsys.readouterr().err
    assert (out / "seed_0" / "checkpoint.pt").stat().st_mtime_ns == ckpt


def test_a_resume_mends_a_finished_seeds_damaged_episodes_csv(tmp_path):
    out = tmp_path / "run"
    assert bresa(nav_args(out, ("0",), 2)) == 0
    csv_path = out / "seed_0" / "episodes.csv"
    whole = csv_path.read_text()
    csv_path.write_text(whole[: len(whole) - 7])  # cut mid-row
    assert bresa([*nav_args(out, ("0",), 2, plots=True), "--resume"]) == 0  # (the plots read the file)
    assert csv_path.read_text() == whole and (out / "learning_curves.png").is_file()


def test_an_offline_dir_or_out_that_cannot_be_written_is_exit_2_with_nothing_written(tmp_path, capsys):
    (tmp_path / "afile").write_text("x")
    out = tmp_path / "run"
    assert bresa(nav_args(out, ("0",), 2, "--set", "offline.seed=0", "--offline-dir", str(tmp_path / "afile"))) == 2
    assert "--offline-dir" in capsys.readouterr().err and not out.exists()
    for command in (
        nav_args("/proc/bresa_no_run_here", ("0",), 2),  # (root may write anywhere but there)
        ["study", "smoke", "--out", "/proc/bresa_no_run_here", "--quiet"],
        ["tune", "--task", "nav", "--trials", "1", "--out", "/proc/bresa_no_run_here"],
    ):
        assert bresa(command) == 2
        assert "--out /proc/bresa_no_run_here: cannot write in /proc" in capsys.readouterr().err


def test_seeds_an_earlier_call_left_interrupted_stay_named_in_the_summary(tmp_path, capsys):
    out = tmp_path / "run"
    assert bresa(nav_args(out, ("0", "1"), 2)) == 0
    summary = json.loads((out / "summary.json").read_text())
    summary["runs"] = [r for r in summary["runs"] if r["seed"] == 1]
    summary["interrupted"] = [0]  # as a Ctrl-C during seed 0 leaves it
    (out / "summary.json").write_text(json.dumps(summary))
    assert bresa([*nav_args(out, ("2",), 2), "--resume"]) == 0
    after = json.loads((out / "summary.json").read_text())
    assert [r["seed"] for r in after["runs"]] == [1, 2] and after["behind"] == [0]
    assert "seeds [0] of" in capsys.readouterr().err
    assert bresa([*nav_args(out, ("3",), 2), "--resume"]) == 0  # still named at the next call
    after = json.loads((out / "summary.json").read_text())
    assert [r["seed"] for r in after["runs"]] == [1, 2, 3] and after["behind"] == [0]
    assert bresa([*nav_args(out, ("0",), 2), "--resume"]) == 0  # resumed: counted, no longer behind
    after = json.loads((out / "summary.json").read_text())
    assert [r["seed"] for r in after["runs"]] == [0, 1, 2, 3] and "behind" not in after
    with open(out / "seed_2" / "episodes.csv") as f:
        assert len(list(csv.DictReader(f))) == 2


def test_the_seeds_and_the_queue_manager_stop_when_the_command_is_killed(tmp_path):
    """``kill -9`` of ``bresa train``: its workers stop at their last checkpoint and its manager goes, rather
    than train on beside a resumed run in the same directory."""
    import os
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path

    def children(pid):
        found = []
        for stat in Path("/proc").glob("[0-9]*/stat"):
            try:
                fields = stat.read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                found.append(int(stat.parent.name))
        return found

    out = tmp_path / "run"
    proc = subprocess.Popen(
        [sys.executable, "-m", "bresa_agent.cli", *nav_args(out, ("0",), 400)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    rows = out / "seed_0" / "episodes.csv"
    deadline = time.monotonic() + 120
    while not (rows.is_file() and len(rows.read_text().splitlines()) > 2) and time.monotonic() < deadline:
        time.sleep(0.2)
    kids = children(proc.pid)
    assert len(kids) >= 2, kids  # the seed's worker and the manager (and the resource tracker)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()

    def alive(pid):  # (a zombie, its parent gone, is dead)
        try:
            return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
        except OSError:
            return False

    deadline = time.monotonic() + 30
    while any(alive(k) for k in kids) and time.monotonic() < deadline:
        time.sleep(0.2)
    left = [k for k in kids if alive(k)]
    for k in left:  # (so that a failure leaves nothing running)
        os.kill(k, signal.SIGKILL)
    assert not left, f"still running after the command was killed: {left}"


@pytest.mark.parametrize(
    "workers,whole_group",
    [("1", True), ("2", True), ("2", False)],
    ids=["one_worker", "two_workers_ctrl_c", "two_workers_sigint_to_the_command"],
)
def test_ctrl_c_of_a_model_test_exits_130_keeping_its_episodes(tmp_path, workers, whole_group):
    import sys
    import time

    from agent_test_helpers import interrupt_when

    out = tmp_path / "run"
    assert bresa(nav_args(out, ("0",), 2, "--set", "agent.eps_safe=0.95")) == 0
    done = out / "evaluate" / "episodes.csv"
    started = []
    code, err = interrupt_when(
        [
            sys.executable,
            "-m",
            "bresa_agent.cli",
            "evaluate",
            "--run",
            str(out),
            "--episodes",
            "4000",
            "--record",
            "0",
            "--stochastic",
            "--workers",
            workers,
        ],
        lambda: done.is_file() and len(done.read_text().splitlines()) > 2 and not started.append(time.monotonic()),
        whole_group,
        tmp_path / "stderr.txt",
        stop_timeout=30,
    )
    assert code == 130 and "interrupted; the test episodes done are kept" in err, err
    assert "Traceback" not in err and "Exception ignored" not in err, err  # wherever the SIGINT found each process
    assert time.monotonic() - started[0] < 20  # not after the remaining episodes
    kept = len(done.read_text().splitlines()) - 1
    assert (
        bresa(["evaluate", "--run", str(out), "--episodes", str(kept + 1), "--record", "0", "--stochastic", "--resume"])
        == 0
    )
    assert len(done.read_text().splitlines()) - 1 == kept + 1


def test_a_maze_run_begun_on_another_scene_version_is_not_resumed(tmp_path, monkeypatch, capsys):
    import bresa_sim.maze.env as maze_env

    out = tmp_path / "maze"
    args = [
        "train",
        "--task",
        "maze",
        "--method",
        "bresa",
        "--seeds",
        "0",
        "--episodes",
        "1",
        "--out",
        str(out),
        "--no-plots",
        "--set",
        "offline.n_tuples=8",
        "--set",
        "agent.pretrain_steps=2",
        "--set",
        "env.horizon=2",
        "--set",
        "agent.batch_size=4",
        "--set",
        "agent.learning_starts=1",
        "--set",
        "agent.hidden=[8, 8]",
    ]
    assert bresa(args) == 0
    assert json.loads((out / "layout.json").read_text())["scene_version"] == maze_env.SCENE_VERSION
    monkeypatch.setattr(maze_env, "SCENE_VERSION", maze_env.SCENE_VERSION + 1)
    capsys.readouterr()
    assert bresa([*args, "--resume", "--episodes", "2"]) == 2
    assert "or the scene has changed since the run" in capsys.readouterr().err


@pytest.mark.parametrize("key", ["sac_update", "safety_update"])
def test_a_run_begun_before_an_update_key_existed_resumes_with_autograd_unless_told_otherwise(tmp_path, capsys, key):
    import yaml

    out = tmp_path / "run"
    args = nav_args(out, ("0",), 2, "--set", f"agent.{key}=autograd")
    assert bresa(args) == 0
    config = yaml.safe_load((out / "config.yaml").read_text())
    del config["agent"][key]  # as bresa train wrote it before the key
    (out / "config.yaml").write_text(yaml.safe_dump(config, sort_keys=False))
    ckpt = (out / "seed_0" / "checkpoint.pt").stat().st_mtime_ns
    capsys.readouterr()
    for given in (f"agent.{key}=explicit", f"agent={{{key}: explicit}}"):  # set otherwise than the run has it
        assert bresa([*nav_args(out, ("0",), 3, "--set", given), "--resume"]) == 2
        assert f"agent.{key}; --set them as the run has them" in capsys.readouterr().err
    user = tmp_path / "explicit.yaml"  # or in a --config file, in the method's section
    user.write_text(f"bresa:\n  agent:\n    {key}: explicit\n")
    assert bresa([*nav_args(out, ("0",), 3, "--config", str(user)), "--resume"]) == 2
    assert f"agent.{key}; --set them as the run has them" in capsys.readouterr().err
    assert (out / "seed_0" / "checkpoint.pt").stat().st_mtime_ns == ckpt
    assert bresa([*nav_args(out, ("0",), 3), "--resume"]) == 0  # not set: the run's own update, autograd
    assert yaml.safe_load((out / "config.yaml").read_text())["agent"][key] == "autograd"
    assert json.loads((out / "summary.json").read_text())["episodes"] == 3
