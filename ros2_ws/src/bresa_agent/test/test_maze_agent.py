"""The maze task through the agent: offline data (Sec. IV-B.2a), a short training run through the CLI
for both methods, the model test (`bresa evaluate`), the benchmark, and bad input with exit code 2."""

import json
import subprocess
import sys

import numpy as np
import pytest

from bresa_agent.cli import main as bresa
from bresa_agent.config import load_run_config
from bresa_agent.learning.offline_data import collect_maze
from bresa_agent.training.tasks import make_env

MAZE_SMALL = [
    "offline.n_tuples=150",
    "agent.pretrain_steps=20",
    "agent.batch_size=32",
    "agent.hidden=[32, 32]",
    "agent.learning_starts=8",
    "agent.buffer_size=5000",
    "env.horizon=6",
]


def _sets(overrides):
    return [a for s in overrides for a in ("--set", s)]


def test_offline_maze_data_follows_the_paper():
    run = load_run_config("maze", "bresa", overrides=["offline.n_tuples=300"])
    env = make_env(run)
    env.reset(seed=0)
    off = collect_maze(env, run.offline, np.random.default_rng(0))
    a = off.data.action
    sizes = np.linalg.norm(a[:, :2], axis=1)
    assert len(off) == 300 and off.attempted >= 300
    assert sizes.max() <= 0.03 + 1e-12 and (a[:, 2:] >= 300).all() and (a[:, 2:] <= 1000).all()
    # Exp(1) * a_max truncated at a_max has mean (1 - 2/e) / (1 - 1/e) = 0.418 a_max
    assert abs(sizes.mean() / 0.03 - 0.418) < 0.05
    # every start lies in one of the five areas of the channel
    layout = env.layout
    arcs = np.array([layout.project(s[:2])[0] / layout.length for s in off.data.obs])
    near = np.min(np.abs(arcs[:, None] - np.array(layout.offline_areas)[None]), axis=1)
    assert (near <= 0.06 / layout.length).mean() > 0.5  # consecutive actions may leave the area
    # a violation is a measured force above 30 N after the action
    forces = np.linalg.norm(off.data.next_obs[:, 6:9], axis=1)
    assert off.violations == int(off.data.cost.sum()) > 0  # seed 0 has 2 in its 300
    assert (forces[off.data.cost == 1] > 30.0).all()
    env2 = make_env(run)
    env2.reset(seed=0)  # the env's RNG places the spheres
    again = collect_maze(env2, run.offline, np.random.default_rng(0))
    np.testing.assert_array_equal(again.data.action, a)
    np.testing.assert_array_equal(again.data.next_obs, off.data.next_obs)


def test_maze_training_evaluate_and_bad_input_through_the_cli(tmp_path, capsys):
    for method in ("bresa", "baseline"):
        out = tmp_path / method
        args = [
            "train",
            "--task",
            "maze",
            "--method",
            method,
            "--seeds",
            "0",
            "--episodes",
            "2",
            "--out",
            str(out),
            "--workers",
            "1",
            *_sets(MAZE_SMALL),
        ]
        assert bresa(args) == 0
        summary = json.loads((out / "summary.json").read_text())
        assert summary["task"] == "maze" and summary["runs"][0]["episodes"] == 2
        assert json.loads((out / "seed_0" / "offline.json").read_text())["tuples"] == 150
        assert (out / "seed_0" / "trajectories" / "episode_2_actions.csv").is_file()
        assert (out / "maze_seed_0_episode_2.png").stat().st_size > 10_000  # Fig. 9
    capsys.readouterr()
    assert bresa(["evaluate", "--task", "maze", "--run", str(tmp_path / "bresa"), "--episodes", "2"]) == 0
    printed = capsys.readouterr().out
    result = json.loads((tmp_path / "bresa" / "evaluate.json").read_text())
    assert result["runs"] == 2 and result["method"] == "bresa" and result["seed"] == 0
    assert 0 <= result["successes"] <= 2 and result["success_rate"] == result["successes"] / 2
    assert "success rate" in printed and (tmp_path / "bresa" / "evaluate" / "episode_1.png").is_file()
    quiet = ["evaluate", "--task", "maze", "--run", str(tmp_path / "bresa"), "--out", str(tmp_path / "quiet.json")]
    assert bresa([*quiet, "--episodes", "1", "--record", "0"]) == 0  # resumed with a recording: no episode 1's to plot
    assert bresa([*quiet, "--episodes", "2", "--resume"]) == 0 and not (tmp_path / "quiet" / "episode_1.png").exists()
    # the arm pushed at random (the paper's stick, in simulation), a push every 12 ms (the episodes are
    # short) and no reflex (which holds this barely trained arm before any tick): its own file and plot
    assert (
        bresa(
            [
                "evaluate",
                "--task",
                "maze",
                "--run",
                str(tmp_path / "bresa"),
                "--episodes",
                "2",
                "--eps-safe",
                "1",
                "--set",
                "env.push_force=10",
                "--set",
                "env.push_rate=500",
                "--set",
                "env.push_duration=0.01",
            ]
        )
        == 0
    )
    name = "evaluate_eps1_push_force10_push_rate500_push_duration0.01"
    pushed = json.loads((tmp_path / "bresa" / f"{name}.json").read_text())
    assert pushed["env"][0] == "env.push_force=10" and pushed["runs"] == 2
    pushes = (tmp_path / "bresa" / name / "episode_1_pushes.csv").read_text().splitlines()
    assert pushes[0] == "t,fx,fy,duration" and len(pushes) > 1
    assert all(abs(np.hypot(*map(float, row.split(",")[1:3])) - 10) < 1e-3 for row in pushes[1:])
    assert (tmp_path / "bresa" / name / "episode_1.png").stat().st_size > 10_000
    assert not (tmp_path / "bresa" / "evaluate" / "episode_1_pushes.csv").exists()  # none without pushes
    assert bresa(["evaluate", "--task", "maze", "--run", str(tmp_path / "bresa"), "--set", "env.push_force=-1"]) == 2
    assert "push force must be a number >= 0" in capsys.readouterr().err
    # bad input: exit code 2, a clear message, nothing written
    assert bresa(["evaluate", "--task", "nav", "--run", str(tmp_path / "bresa")]) == 2
    assert "is a 'maze' run, not 'nav'" in capsys.readouterr().err
    bad = tmp_path / "bad"
    assert (
        bresa(["train", "--task", "maze", "--method", "bresa", "--out", str(bad), "--set", "env.stiffness_min=1200"])
        == 2
    )
    assert "stiffness_min < stiffness_max" in capsys.readouterr().err and not bad.exists()
    assert bresa(["train", "--task", "maze", "--method", "bresa", "--out", str(bad), "--set", "env.a_max=-1"]) == 2
    assert not bad.exists()


def test_bench_control_prints_one_json_object():
    cmd = [
        sys.executable,
        "-m",
        "bresa_agent.cli",
        "bench",
        "control",
        "--task",
        "maze",
        "--json",
        "--seconds",
        "1",
        "--episode-horizon",
        "2",
        *_sets(["agent.hidden=[32,32]", "agent.batch_size=32", "agent.learning_starts=4"]),
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    for key in ("ticks_per_s", "realtime_factor", "impedance_us_p99", "critic_us_p99", "episode_wall_s"):
        assert result[key] > 0
    assert result["realtime_factor"] == pytest.approx(result["ticks_per_s"] / 1000.0)
    assert 0.0 <= result["host_steal_share"] <= 1.0 and result["host_busy_cores"] > 0
    nav = subprocess.run(cmd[:5] + ["--task", "nav"], capture_output=True, text=True, timeout=120)
    assert nav.returncode == 2  # (the 1 kHz loop is the maze's: argparse names the one choice)
    last = nav.stderr.splitlines()[-1]  # (Python 3.12.8 and later drop the quotes of the choices)
    assert last.startswith("bresa bench control: error: argument --task: invalid choice: 'nav'") and "maze" in last


def test_bench_control_times_the_tick_and_its_mj_step():
    """``tick_over_step`` is the whole tick's p50 over the p50 of the mj_step inside it, from the same ticks
    (a figure, not a threshold: the speed target is the benchmark's to print)."""
    from bresa_agent.bench.benchmarks import bench_control

    r = bench_control("maze", 0.5, 1, ["agent.hidden=[32,32]", "agent.batch_size=32", "agent.learning_starts=4"])
    assert r["tick_over_step"] == pytest.approx(r["tick_us_p50"] / r["mj_step_us_p50"], rel=1e-12)
    assert 0 < r["mj_step_us_p50"] < r["tick_us_p50"] <= r["tick_us_p99"] and r["mj_step_us_p50"] <= r["mj_step_us_p99"]
    # every tick steps once; the first tick of each decision is not timed as a tick
    assert r["timed_steps"] >= r["ticks"] > r["timed_ticks"] > 0


def test_bench_control_sums_the_compiled_calls_of_a_tick_and_restores_them():
    """``native_over_step`` is the p50 of the compiled calls' time per tick (mj_step among them) over
    the p50 of their mj_step; every compiled call of a tick went through its timer (a call site that
    escaped one would run fewer times than the ticks counted), and every call site it timed is the
    compiled function again afterwards."""
    import bresa_core.ensemble_mlp
    import bresa_core.impedance
    import bresa_core.impedance_kernels
    import bresa_sim.maze.physics
    from bresa_agent.bench.benchmarks import bench_control
    from bresa_agent.bench.tick_timer import KERNELS, PINOCCHIO_CALLS, pin

    before = {name: getattr(pin, name) for name in PINOCCHIO_CALLS}
    r = bench_control("maze", 0.5, 1, ["agent.hidden=[32,32]", "agent.batch_size=32", "agent.learning_starts=4"])
    assert r["native_over_step"] == pytest.approx(r["native_us_p50"] / r["native_mj_step_us_p50"], rel=1e-12)
    assert 0 < r["native_mj_step_us_p50"] < r["native_us_p50"] and r["native_timed_ticks"] > 0
    timed = [name for _, name in KERNELS] + list(PINOCCHIO_CALLS) + ["mj_step"]
    assert sorted(r["native_calls"]) == sorted(timed)
    assert all(r["native_calls"][name] >= r["native_timed_ticks"] for name in timed), r["native_calls"]
    assert {name: getattr(pin, name) for name in PINOCCHIO_CALLS} == before
    assert bresa_core.impedance.forward_tick is bresa_core.impedance_kernels.forward_tick
    assert bresa_core.impedance.trajectory_torque is bresa_core.impedance_kernels.trajectory_torque
    assert type(bresa_core.ensemble_mlp._forward).__name__ == "CPUDispatcher"
    assert type(bresa_sim.maze.physics._after_step).__name__ == "CPUDispatcher"


def test_a_training_run_goes_on_past_episodes_whose_simulation_went_unstable(tmp_path, monkeypatch):
    """Pushes of 1e12 N make MuJoCo diverge (mjWARN_BADQACC) within a few ticks of an episode: each such
    episode ends with its error in episodes.csv, the run trains on to its last episode and counts them."""
    monkeypatch.chdir(tmp_path)  # MuJoCo writes its warnings to MUJOCO_LOG.TXT in the working directory
    out = tmp_path / "run"
    sets = [*MAZE_SMALL, "offline.n_tuples=40", "env.push_force=1e12", "env.push_rate=1000", "env.push_duration=0.01"]
    assert (
        bresa(
            [
                "train",
                "--task",
                "maze",
                "--method",
                "bresa",
                "--seeds",
                "0",
                "--episodes",
                "3",
                "--out",
                str(out),
                "--workers",
                "1",
                "--no-plots",
                *_sets(sets),
            ]
        )
        == 0
    )
    rows = (out / "seed_0" / "episodes.csv").read_text().splitlines()
    errors = [r for r in rows[1:] if r.split(",")[-1]]
    assert len(rows) == 4 and errors and all("simulation unstable" in r for r in errors)
    run = json.loads((out / "summary.json").read_text())["runs"][0]
    assert run["episodes"] == 3 and run["errors"] == len(errors)
    assert (out / "seed_0" / "checkpoint.pt").is_file()
