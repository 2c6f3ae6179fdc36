"""The `bresa` command mirrors the ros2 run executables; the benchmark prints its figures."""
import json
import subprocess
import sys

import pytest

from bresa_agent.cli import executables, main as bresa


def test_executables_are_the_packages_console_scripts():
    assert {"train", "compare", "bench"} <= set(executables("bresa_agent"))


def test_dispatch_usage_and_unknown_executables(capsys):
    assert bresa([]) == 2
    assert bresa(["--help"]) == 0
    assert "ros2 run bresa_agent train" in capsys.readouterr().out
    assert bresa(["no_such_exe"]) == 2
    assert "no executable 'no_such_exe'" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_:
        bresa(["train", "--help"])
    assert exit_.value.code == 0
    assert "--method" in capsys.readouterr().out


def test_compare_of_a_missing_run_is_a_clear_error(tmp_path, capsys):
    assert bresa(["compare", str(tmp_path / "nope")]) == 2
    assert "summary.json does not exist" in capsys.readouterr().err


def test_bench_train_prints_one_json_object():
    sets = ["agent.hidden=[32,32]", "agent.batch_size=32", "env.horizon=20"]
    cmd = [sys.executable, "-m", "bresa_agent.cli", "bench", "train", "--task", "nav", "--json",
           "--updates", "20", "--fill", "300"] + [a for s in sets for a in ("--set", s)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    for key in ("updates_per_s", "sb3_updates_per_s", "ratio_vs_sb3", "decisions_per_s", "sb3_decisions_per_s"):
        assert result[key] > 0
    assert result["threads"] == 1 and result["hidden"] == [32, 32]
    assert result["ratio_vs_sb3"] == pytest.approx(result["updates_per_s"] / result["sb3_updates_per_s"])
    assert result["ratio_vs_sb3_mean_time"] > 0
    assert 0.0 <= result["host_steal_share"] <= 1.0 and result["host_busy_cores"] > 0
    # the floor: a safety update is part of an agent update; the floor is the agent update's FLOPs at the peak
    assert 0 < result["safety_update_gflop"] < result["agent_update_gflop"] < 0.1  # 32-32 networks, batch 32
    assert result["agent_update_floor_ms"] == pytest.approx(result["agent_update_gflop"] / result["matmul_peak_gflops"] * 1e3)
    assert 0 < result["agent_update_peak_share"] < 1
