"""The `bresa` command mirrors the ros2 run executables; the benchmark prints its figures."""

import json
import subprocess
import sys

import pytest

from bresa_agent.cli import executables
from bresa_agent.cli import main as bresa


def test_executables_are_the_packages_console_scripts():
    assert {"train", "compare", "bench"} <= set(executables("bresa_agent"))


def test_dispatch_usage_and_unknown_executables(capsys):
    assert bresa([]) == 2  # no command: the usage on stderr, as a usage error
    bare = capsys.readouterr()
    assert bare.out == "" and "ros2 run bresa_agent <command>" in bare.err
    assert bresa(["--help"]) == 0
    asked = capsys.readouterr()
    assert "ros2 run bresa_agent <command>" in asked.out and asked.err == ""
    assert bresa(["no_such_exe"]) == 2
    assert "no executable 'no_such_exe'" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_:
        bresa(["train", "--help"])
    assert exit_.value.code == 0
    assert "--method" in capsys.readouterr().out


def test_compare_of_a_missing_run_is_a_clear_error(tmp_path, capsys):
    assert bresa(["compare", str(tmp_path / "nope")]) == 2
    assert "summary.json does not exist" in capsys.readouterr().err


def test_compare_refuses_runs_of_two_tasks_and_a_chart_name_it_cannot_write(tmp_path, capsys):
    def run(name, task, episodes, **drop):
        summary = {
            "task": task,
            "method": "bresa",
            "episodes": episodes,
            "mean_successes": 2.0,
            "mean_violations": 1.0,
            "runs": [{"seed": 0, "successes": 2, "violations": 1}],
        }
        (tmp_path / name).mkdir()
        (tmp_path / name / "summary.json").write_text(json.dumps({k: v for k, v in summary.items() if k not in drop}))
        return str(tmp_path / name)

    nav, maze, short = run("nav", "nav", 120), run("maze", "maze", 500), run("short", "nav", 30)
    for args, message in [
        ([nav, maze], "the runs are of different tasks"),
        ([nav, run("old", "nav", 120, mean_violations=0)], "not a `bresa train` summary"),
        ([nav, short, "--out", str(tmp_path / "chart.xyz")], "not a chart file name"),
    ]:
        assert bresa(["compare", *args]) == 2
        captured = capsys.readouterr()
        assert message in captured.err and captured.out == ""  # no table printed before the error
    assert bresa(["compare", nav, short]) == 0 and (tmp_path / "comparison.png").is_file()
    assert "different numbers of episodes (" in capsys.readouterr().err


@pytest.mark.parametrize(
    "args,message",
    [
        (["train", "--fill", "0"], "--fill must be >= 1, got 0"),
        (["train", "--updates", "-1"], "--updates must be >= 1, got -1"),
        (["control", "--seconds", "nan"], "--seconds must be a positive number"),
        (["graph", "--seconds", "0"], "--seconds must be a positive number"),
    ],
)
def test_bench_flags_out_of_range_exit_2(args, message, capsys):
    assert bresa(["bench", *args]) == 2 and message in capsys.readouterr().err


def test_bench_train_prints_one_json_object():
    sets = ["agent.hidden=[32,32]", "agent.batch_size=32", "env.horizon=20"]
    cmd = [
        sys.executable,
        "-m",
        "bresa_agent.cli",
        "bench",
        "train",
        "--task",
        "nav",
        "--json",
        "--updates",
        "20",
        "--fill",
        "300",
    ] + [a for s in sets for a in ("--set", s)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    for key in ("updates_per_s", "sb3_updates_per_s", "ratio_vs_sb3", "decisions_per_s", "sb3_decisions_per_s"):
        assert result[key] > 0
    assert result["threads"] == 1 and result["hidden"] == [32, 32]
    assert result["sac_update"] == result["safety_update"] == "autograd"
    assert result["ratio_vs_sb3"] == pytest.approx(result["updates_per_s"] / result["sb3_updates_per_s"])
    assert result["ratio_vs_sb3_mean_time"] > 0
    assert 0.0 <= result["host_steal_share"] <= 1.0 and result["host_busy_cores"] > 0
    # the floor: a safety update is part of an agent update; the floor is the agent update's FLOPs at the peak
    assert 0 < result["safety_update_gflop"] < result["agent_update_gflop"] < 0.1  # 32-32 networks, batch 32
    assert result["agent_update_floor_ms"] == pytest.approx(
        result["agent_update_gflop"] / result["matmul_peak_gflops"] * 1e3
    )
    assert 0 < result["agent_update_peak_share"] < 1


def test_a_ctrl_c_in_the_interpreters_exit_after_the_command_is_ignored(tmp_path):
    """A Ctrl-C that lands once the command is done, in an atexit callback (torch registers some), would
    print "Exception ignored in atexit callback ... KeyboardInterrupt"; the command's exit code stands."""
    import os
    import signal
    import subprocess
    import sys
    import time

    marker = tmp_path / "exiting"
    code = (
        "import atexit, sys, time\n"
        f"atexit.register(lambda: (open({str(marker)!r}, 'w').close(), time.sleep(3)))  # (runs last)\n"
        "from bresa_agent.cli import main\n"
        "sys.argv = ['bresa', 'trigger', '--help']\n"
        "sys.exit(main())\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not marker.exists():
        assert proc.poll() is None and time.monotonic() < deadline, proc.stderr.read()
        time.sleep(0.01)
    os.kill(proc.pid, signal.SIGINT)
    err = proc.communicate(timeout=30)[1]
    assert proc.returncode == 0, err
    assert "Traceback" not in err and "Exception ignored" not in err, err


def test_a_reader_that_went_away_ends_the_command_without_a_traceback():
    """``bresa faults --list | head -1``: the pipe's reader gone before the command writes (here: its end
    closed before the start), the command ends with the shell's SIGPIPE code and prints nothing to stderr."""
    import os

    read_end, write_end = os.pipe()
    os.close(read_end)
    try:
        proc = subprocess.run(
            [sys.executable, "-m", "bresa_agent.cli", "faults", "--list"],
            stdout=write_end,
            stderr=subprocess.PIPE,
            text=True,
            timeout=120,
        )
    finally:
        os.close(write_end)
    assert proc.returncode == 141, proc.stderr
    assert proc.stderr == ""


def test_a_broken_pipe_that_is_not_stdouts_is_the_commands_own_error():
    """Only a reader of stdout that went away ends a command quietly; a pipe of its own that breaks (to a
    child, a worker) is raised as it was."""
    import os

    from bresa_agent.cli import run_entry

    read_end, write_end = os.pipe()
    os.close(read_end)
    try:
        with pytest.raises(BrokenPipeError):
            run_entry("bresa test", lambda: os.write(write_end, b"x"))
    finally:
        os.close(write_end)
