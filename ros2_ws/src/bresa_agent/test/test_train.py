"""Training through the CLI: outputs, seeded determinism, resume, and clear errors with nothing written."""

import csv
import json
import subprocess
import sys

import pytest
import torch

from bresa_agent.cli import main as bresa
from bresa_agent.training.seed_run import train_seed

from agent_test_helpers import SMALL, interrupt_when


def rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def test_seeded_determinism_and_resume_equals_an_uninterrupted_run(small_run, tmp_path):
    # a permissive threshold, so that the agent moves and the noise and policies matter
    run4 = small_run("bresa", episodes=4, extra=["checkpoint_every=2", "agent.eps_safe=0.95"])
    a = train_seed(run4, 7, tmp_path / "a")
    b = train_seed(run4, 7, tmp_path / "b")
    assert rows(tmp_path / "a/episodes.csv") == rows(tmp_path / "b/episodes.csv")
    # interrupted after episode 2 (its checkpoint), then resumed to 4
    run2 = small_run("bresa", episodes=2, extra=["checkpoint_every=2", "agent.eps_safe=0.95"])
    train_seed(run2, 7, tmp_path / "c")
    c = train_seed(run4, 7, tmp_path / "c", resume=True)
    assert rows(tmp_path / "c/episodes.csv") == rows(tmp_path / "a/episodes.csv")
    assert c["episodes"] == a["episodes"] == 4 and c["successes"] == b["successes"]
    train_seed(run4, 8, tmp_path / "d")
    assert rows(tmp_path / "d/episodes.csv") != rows(tmp_path / "a/episodes.csv")
    assert len({r["return"] for r in rows(tmp_path / "a/episodes.csv")}) > 1  # the episodes differ


def cli_args(out, method="bresa", episodes=2, seeds=("0", "1")):
    args = [
        "train",
        "--task",
        "nav",
        "--method",
        method,
        "--seeds",
        *seeds,
        "--episodes",
        str(episodes),
        "--out",
        str(out),
    ]
    for s in SMALL:
        args += ["--set", s]
    return args


def test_cli_end_to_end_and_compare(tmp_path, capsys):
    for method in ("bresa", "baseline"):
        assert bresa(cli_args(tmp_path / method, method)) == 0
        summary = json.loads((tmp_path / method / "summary.json").read_text())
        assert summary["task"] == "nav" and summary["method"] == method and summary["episodes"] == 2
        assert [r["seed"] for r in summary["runs"]] == [0, 1]
        for r in summary["runs"]:
            assert set(r) == {
                "seed",
                "episodes",
                "successes",
                "violations",
                "reflexes",
                "errors",
                "wall_s",
                "offline_wall_s",
                "pretrain_wall_s",
                "update_wall_s",
            }
            timing = [r["offline_wall_s"], r["pretrain_wall_s"], r["update_wall_s"]]
            assert all(t > 0 for t in timing) and sum(timing) < r["wall_s"]  # the rest: env, logging, ...
            assert r["episodes"] == 2
            assert (tmp_path / method / f"seed_{r['seed']}" / "checkpoint.pt").is_file()
            assert list(rows(tmp_path / method / f"seed_{r['seed']}" / "episodes.csv")[0]) == [
                "episode",
                "return",
                "success",
                "violation",
                "decisions",
                "reflexes",
                "recoveries",
                "error",
            ]
            assert any((tmp_path / method / f"seed_{r['seed']}" / "tb").glob("events.out.tfevents.*"))
            offline = json.loads((tmp_path / method / f"seed_{r['seed']}" / "offline.json").read_text())
            assert offline["violations"] > 0 and 0.0 <= offline["pretrained/risk_auc"] <= 1.0
            assert 0.0 <= offline["pretrained/safe_above_eps"] <= 1.0
        assert "mean_successes" in summary and "mean_violations" in summary
        assert (tmp_path / method / "learning_curves.png").stat().st_size > 10_000
        assert (tmp_path / method / "trajectories.png").stat().st_size > 10_000
    baseline_runs = json.loads((tmp_path / "baseline" / "summary.json").read_text())["runs"]
    assert all(r["reflexes"] == 0 for r in baseline_runs)
    capsys.readouterr()
    assert bresa(["compare", str(tmp_path / "bresa"), str(tmp_path / "baseline")]) == 0
    printed = capsys.readouterr().out
    assert "bresa" in printed and "baseline" in printed and "ratio" in printed
    assert (tmp_path / "comparison.png").stat().st_size > 10_000
    for root in (tmp_path, tmp_path / "bresa"):  # the report of runs side by side, and of one run
        assert bresa(["report", str(root)]) == 0 and "| runs | bresa | 2 |" in (root / "report.md").read_text()
    # a second run into the same directory is refused; --resume continues (nothing left to do)
    assert bresa(cli_args(tmp_path / "bresa")) == 2
    assert bresa([*cli_args(tmp_path / "bresa"), "--resume"]) == 0
    # resuming with a different config is refused, and the run is left as it was
    before = (tmp_path / "bresa" / "summary.json").read_text()
    assert bresa([*cli_args(tmp_path / "bresa"), "--resume", "--set", "agent.eps_safe=0.5"]) == 2
    assert "differs from the run being resumed" in capsys.readouterr().err
    assert (tmp_path / "bresa" / "summary.json").read_text() == before
    # training on: --resume with a larger --episodes takes each seed on from its checkpoint, the same as a
    # run of that many from the start (the paper trained its best maze seed on to 1500 for the robot)
    assert bresa([*cli_args(tmp_path / "bresa"), "--resume", "--set", "agent.eps_safe=0.5"]) == 2
    assert "agent.eps_safe" in capsys.readouterr().err  # the key that differs
    assert bresa([*cli_args(tmp_path / "bresa", episodes=3), "--resume"]) == 0
    assert json.loads((tmp_path / "bresa" / "summary.json").read_text())["episodes"] == 3
    assert bresa(cli_args(tmp_path / "direct", episodes=3)) == 0
    for seed in (0, 1):
        extended = rows(tmp_path / "bresa" / f"seed_{seed}" / "episodes.csv")
        assert len(extended) == 3 and extended == rows(tmp_path / "direct" / f"seed_{seed}" / "episodes.csv")
    capsys.readouterr()
    assert bresa([*cli_args(tmp_path / "bresa", episodes=2), "--resume"]) == 2  # fewer: refused
    assert "trains to 3; a resumed run trains on to as many or more" in capsys.readouterr().err
    no_count = [a for a in cli_args(tmp_path / "bresa") if a not in ("--episodes", "2")]  # keeps its 3
    assert bresa([*no_count, "--resume"]) == 0
    assert json.loads((tmp_path / "bresa" / "summary.json").read_text())["episodes"] == 3
    assert bresa([*no_count, "--resume", "--set", "episodes=2"]) == 2  # a count set otherwise is the same
    assert "episodes 2 (--set): the run in" in capsys.readouterr().err
    # a resume of some seeds keeps the others that an earlier call finished in the summary
    assert bresa([*cli_args(tmp_path / "bresa", episodes=3, seeds=("1",)), "--resume"]) == 0
    assert [r["seed"] for r in json.loads((tmp_path / "bresa" / "summary.json").read_text())["runs"]] == [0, 1]
    # one seed trained on further: the other one, behind it, is named and not averaged in
    assert bresa([*cli_args(tmp_path / "bresa", episodes=4, seeds=("1",)), "--resume"]) == 0
    summary = json.loads((tmp_path / "bresa" / "summary.json").read_text())
    assert [(r["seed"], r["episodes"]) for r in summary["runs"]] == [(1, 4)] and summary["behind"] == [0]
    assert "seeds [0] of" in capsys.readouterr().err
    # a damaged checkpoint: exit 2 before any training, naming the file and what to do, the file left as it was
    ckpt = tmp_path / "direct" / "seed_0" / "checkpoint.pt"
    ckpt.write_bytes(ckpt.read_bytes()[:10_000])
    assert bresa([*cli_args(tmp_path / "direct", episodes=4, seeds=("0",)), "--resume"]) == 2
    err = capsys.readouterr().err
    assert f"checkpoint {ckpt} is damaged (not a whole zip archive" in err and "move it away" in err
    assert ckpt.stat().st_size == 10_000


@pytest.mark.parametrize(
    "args,message",
    [
        (["--task", "maze9", "--method", "bresa"], "--task: invalid choice: 'maze9'"),
        (["--task", "nav", "--method", "ppo"], "--method: invalid choice: 'ppo'"),
        (["--task", "nav", "--method", "bresa", "--set", "agent.nope=3"], "unknown config key 'agent.nope'"),
        (["--task", "nav", "--method", "bresa", "--set", "env.sigma=-1"], "sigma must be >= 0, got -1"),
        (["--task", "nav", "--method", "bresa", "--set", "agent.eps_safe=1.2"], "eps_safe must be in"),
        (["--task", "nav", "--method", "bresa", "--seeds", "-1", "0"], "--seeds must be in [0, 2^32 - 1], got [-1]"),
        (["--task", "nav", "--method", "bresa", "--seeds", str(2**64)], f"got [{2**64}]"),
        (["--task", "nav", "--method", "bresa", "--set", "env.a_max=1e39"], "a_max must be <= 1e+06, got 1e+39"),
        (["--task", "nav", "--method", "bresa", "--set", "env.minor_action_size=1e-9"], "minor actions per decision"),
    ],
)
def test_bad_input_exits_2_naming_the_value_and_writes_nothing(tmp_path, args, message):
    out = tmp_path / "run"
    proc = subprocess.run(
        [sys.executable, "-m", "bresa_agent.cli", "train", *args, "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2, proc.stderr
    assert message in proc.stderr
    assert not out.exists()


def test_model_test_is_the_same_on_two_workers_and_resumes(tmp_path, capsys):
    from bresa_agent.training.model_test import evaluate

    run = tmp_path / "bresa"
    assert bresa(cli_args(run, seeds=("0",), episodes=2) + ["--set", "agent.eps_safe=0.95", "--no-plots"]) == 0
    one = evaluate(run, 4, test_seed=3, record=0, deterministic=False)
    rows_one = rows(run / "evaluate/episodes.csv")
    two = evaluate(run, 4, test_seed=3, record=0, deterministic=False, workers=2)
    assert two == one and rows(run / "evaluate/episodes.csv") == rows_one
    assert len({r["return"] for r in rows_one}) > 1  # each episode draws its own randomness
    # interrupted after 2 episodes, then resumed to 4: the same as an uninterrupted test
    evaluate(run, 2, test_seed=3, record=0, deterministic=False)
    assert len(rows(run / "evaluate/episodes.csv")) == 2
    assert evaluate(run, 4, test_seed=3, record=0, deterministic=False, resume=True) == one
    assert rows(run / "evaluate/episodes.csv") == rows_one
    assert evaluate(run, 4, test_seed=4, record=0, deterministic=False)["runs"] == 4
    assert rows(run / "evaluate/episodes.csv") != rows_one  # another test seed: other episodes
    assert evaluate(run, 4, test_seed=4, record=0, deterministic=False, resume=True)["runs"] == 4  # all held
    # a shorter test resumed from it: its file holds the test's episodes only, as its summary counts them
    assert evaluate(run, 2, test_seed=4, record=0, deterministic=False, resume=True)["runs"] == 2
    assert [r["episode"] for r in rows(run / "evaluate/episodes.csv")] == ["1", "2"]
    # the violation trace: one file per violating episode, ending at the violation, and their summary
    traced = evaluate(run, 4, test_seed=3, record=0, deterministic=False, trace=True, out_dir=run / "traced")
    assert {k: traced[k] for k in one} == one  # tracing changes nothing
    files = sorted((run / "traced/violations").glob("episode_*.csv"))
    assert traced["violation_trace"]["violations_traced"] == len(files) == one["violations"]
    assert all(rows(f)[-1]["ticks_before"] == "0" and len(rows(f)) <= 300 for f in files)
    capsys.readouterr()
    # resuming another test, or bad workers: exit code 2, and the held episodes are kept
    held = rows(run / "evaluate/episodes.csv")
    assert bresa(["evaluate", "--run", str(run), "--episodes", "4", "--test-seed", "3", "--resume"]) == 2
    assert "holds the test" in capsys.readouterr().err and rows(run / "evaluate/episodes.csv") == held
    assert bresa(["evaluate", "--run", str(run), "--workers", "0"]) == 2
    assert "--workers must be >= 1" in capsys.readouterr().err
    # another --out keeps its episodes in the folder of its stem, beside the default test's
    assert bresa(["evaluate", "--run", str(run), "--episodes", "2", "--stochastic", "--out", str(run / "st.json")]) == 0
    assert len(rows(run / "st/episodes.csv")) == 2 and (run / "st/episode_1.csv").is_file()
    assert rows(run / "evaluate/episodes.csv") == held
    # another threshold: the same test episodes with the reflex at eps_safe 0 (it fires at every decision's
    # first minor action), in a file of its own; the run's own test is untouched
    assert (
        bresa(
            [
                "evaluate",
                "--run",
                str(run),
                "--episodes",
                "2",
                "--test-seed",
                "3",
                "--record",
                "0",
                "--stochastic",
                "--eps-safe",
                "0",
            ]
        )
        == 0
    )
    assert "eps_safe 0:" in capsys.readouterr().out
    low = json.loads((run / "evaluate_eps0.json").read_text())
    low_rows = rows(run / "evaluate_eps0/episodes.csv")
    assert low["eps_safe"] == 0.0 and one["eps_safe"] == 0.95
    assert all(int(r["reflexes"]) == int(r["decisions"]) for r in low_rows)
    assert sum(int(r["reflexes"]) for r in low_rows) > sum(int(r["reflexes"]) for r in rows_one[:2])
    assert rows(run / "evaluate/episodes.csv") == held
    assert bresa(["evaluate", "--run", str(run), "--eps-safe", "1.5"]) == 2
    assert "--eps-safe must be in [0, 1], got 1.5" in capsys.readouterr().err
    assert bresa(["evaluate", "--run", str(run), "--eps-safe", "0.3", "--transport", "ros"]) == 2
    assert "controller.eps_safe:=X" in capsys.readouterr().err  # the graph's reflex reads the controller's
    # a changed env: noisier minor steps on the same test episodes, in a file of its own named by the change
    assert (
        bresa(
            [
                "evaluate",
                "--run",
                str(run),
                "--episodes",
                "2",
                "--test-seed",
                "3",
                "--record",
                "0",
                "--stochastic",
                "--set",
                "env.sigma=1.5",
            ]
        )
        == 0
    )
    assert "eps_safe 0.95, env.sigma=1.5:" in capsys.readouterr().out
    noisy = json.loads((run / "evaluate_sigma1.5.json").read_text())
    assert noisy["env"] == ["env.sigma=1.5"] and noisy["runs"] == 2
    assert rows(run / "evaluate_sigma1.5/episodes.csv") != rows_one[:2]
    assert rows(run / "evaluate/episodes.csv") == held
    assert bresa(["evaluate", "--run", str(run), "--set", "agent.lr=1"]) == 2
    assert "changes its env only (env.KEY=VALUE)" in capsys.readouterr().err
    assert bresa(["evaluate", "--run", str(run), "--set", "env.no_such_key=1"]) == 2
    assert "no_such_key" in capsys.readouterr().err
    assert bresa(["evaluate", "--run", str(run), "--set", "env.sigma=-1"]) == 2
    assert "sigma" in capsys.readouterr().err
    (tmp_path / "a_file").write_text("")
    for bad, says in (
        (["--test-seed", "-1"], "--test-seed must be in [0, 2^32 - 1]"),  # (it deleted the held test)
        (["--out", str(tmp_path / "no_suffix")], "must end in .json"),
        (["--out", str(tmp_path / "a_file" / "x.json")], "a_file is a file, not a directory"),
    ):
        assert bresa(["evaluate", "--run", str(run), "--episodes", "4", "--resume", *bad]) == 2
        assert says in capsys.readouterr().err and rows(run / "evaluate/episodes.csv") == held
    assert bresa(cli_args(tmp_path / "a_file" / "run")) == 2  # training into a file's place too
    assert "a_file is a file, not a directory" in capsys.readouterr().err
    assert not (run / "evaluate_no_such_key1.json").exists() and not (run / "evaluate_sigma-1").exists()
    # the seed trained on since: its old test episodes are another model's, so the test does not resume
    assert (
        bresa([*cli_args(run, seeds=("0",), episodes=3), "--set", "agent.eps_safe=0.95", "--no-plots", "--resume"]) == 0
    )
    capsys.readouterr()
    assert bresa(["evaluate", "--run", str(run), "--episodes", "4", "--resume"]) == 2
    assert "'trained_episodes': 2" in capsys.readouterr().err and rows(run / "evaluate/episodes.csv") == held
    # a damaged summary or run config: a clear error, exit 2
    (run / "summary.json").write_text('{"task": "nav", "method": "bresa", "episodes": 3, "runs": [{"seed": 0}]}')
    assert bresa(["evaluate", "--run", str(run)]) == 2
    assert "not a `bresa train` summary (no runs[0].successes" in capsys.readouterr().err
    (run / "config.yaml").write_text("task: [nav")
    assert bresa(["evaluate", "--run", str(run)]) == 2
    assert "config.yaml: not valid YAML" in capsys.readouterr().err


@pytest.mark.parametrize(
    "runs, best",
    [
        ([(0, 5, 1), (1, 5, 0)], 1),  # 1 and 0 violations tie in the ratio (floored at 1): fewer wins
        ([(0, 0, 3), (1, 0, 0)], 1),
        ([(1, 4, 2), (0, 4, 2)], 0),  # a whole tie: the lower seed, whatever the order of the rows
        ([(0, 9, 3), (1, 5, 1)], 1),  # 5.0 against 3.0
    ],
)
def test_the_best_seed_breaks_ties_by_violations_then_successes_then_the_lower_seed(tmp_path, runs, best):
    from bresa_agent.training.run_records import best_seed

    (tmp_path / "summary.json").write_text(
        json.dumps(
            {
                "task": "nav",
                "method": "bresa",
                "episodes": 1,
                "runs": [{"seed": s, "successes": k, "violations": v} for s, k, v in runs],
            }
        )
    )
    assert best_seed(tmp_path) == best


@pytest.mark.parametrize("whole_group", [False, True], ids=["sigint_to_the_command", "ctrl_c_to_the_group"])
def test_ctrl_c_stops_every_seed_at_its_checkpoint_and_says_how_to_resume(tmp_path, whole_group):
    out = tmp_path / "run"
    args = cli_args(out, episodes=400) + ["--set", "checkpoint_every=1", "--no-plots"]

    def episodes_done(seed):
        csv_path = out / f"seed_{seed}" / "episodes.csv"
        return len(rows(csv_path)) if csv_path.is_file() else 0

    code, err = interrupt_when(
        [sys.executable, "-m", "bresa_agent.cli", *args],
        lambda: all(episodes_done(s) >= 3 for s in (0, 1)),
        whole_group,
        tmp_path / "stderr.txt",
    )
    assert code == 130, err
    assert "interrupted: seeds [0, 1] stopped at their last checkpoint" in err and "--resume" in err
    assert "Traceback" not in err, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] == [0, 1] and summary["runs"] == []
    for s in (0, 1):
        assert (out / f"seed_{s}" / "checkpoint.pt").is_file()


def test_a_second_ctrl_c_stops_the_seeds_at_once_and_keeps_their_checkpoints(tmp_path):
    out = tmp_path / "run"
    args = cli_args(out, episodes=400) + ["--set", "checkpoint_every=1", "--no-plots"]
    ckpt = [out / f"seed_{s}" / "checkpoint.pt" for s in (0, 1)]
    # to the command alone, before it interrupts its seeds itself (INTERRUPT_GRACE_S): they are running
    code, err = interrupt_when(
        [sys.executable, "-m", "bresa_agent.cli", *args],
        lambda: all(p.is_file() for p in ckpt),
        False,
        tmp_path / "stderr.txt",
        times=2,
    )
    assert code == 130, err
    assert "interrupted again: not waiting for the seeds" in err and "--resume" in err
    assert "Traceback" not in err, err
    for p in ckpt:  # the last checkpoints stay whole (written atomically): --resume starts from them
        assert len(torch.load(p, weights_only=False)["rows"]) >= 1
