"""``bresa evaluate`` / ``ros2 run bresa_agent evaluate``: the model test of Table I.

Loads a trained seed of a ``bresa train`` run (default: the best success-violation ratio) and runs it for
``--episodes`` episodes without learning, with the run's method and deterministic task actions; writes
``evaluate.json`` (runs, successes, violations, ratio, success rate). Ctrl-C: exit 130, the episodes kept.

Each test episode draws its randomness (the spheres' places, sampled actions with ``--stochastic``)
from its own seed, ``SeedSequence([test_seed, episode])``: the episodes are independent, so they run on
``--workers`` processes with the same results as on one, and ``RUN/evaluate/episodes.csv`` (written after
every episode; with ``--out X.json``, ``X/episodes.csv``) lets ``--resume`` skip those done.

``--eps-safe X`` tests the trained critic at another threshold, ``--set env.KEY=VALUE`` in a changed env
(e.g. ``env.speed=0.05``, another reference speed of the maze's trajectory): each such test writes
``RUN/evaluate_<changes>.json`` unless ``--out`` says otherwise, and leaves the run's own test untouched.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Sequence

from bresa_agent import atomic, worker_sigint
from bresa_agent.cli import add_set_argument, add_transport_arguments, strip_ros_args
from bresa_agent.config import TASK_ENV_CONFIGS, ConfigError, RunConfig, check_seeds
from bresa_agent.extras import require
from bresa_agent.out_dir import check_out_dir
from bresa_agent.training.model_test import (
    ModelTestStopped,
    default_out,
    evaluate,
    graph_assignments,
    load_run,
    read_rows,
)


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="bresa evaluate", description=__doc__.splitlines()[0])
    p.add_argument("--run", type=Path, required=True, help="a `bresa train` run directory")
    p.add_argument(
        "--task",
        default=None,
        choices=tuple(TASK_ENV_CONFIGS),
        help="the run's task, checked against its config (optional)",
    )
    p.add_argument("--episodes", type=int, default=200, help="test episodes (Table I: 200)")
    p.add_argument("--seed", type=int, default=None, help="the trained seed to test (default: best ratio)")
    p.add_argument("--test-seed", type=int, default=10_000, help="seed of the test episodes' randomness")
    p.add_argument("--record", type=int, default=1, help="episodes whose trajectory is saved and plotted")
    p.add_argument(
        "--video",
        type=Path,
        default=None,
        metavar="FILE.mp4",
        help="the first test episode as a video, .mp4 or .gif (bresa_agent.training.video; the video extra)",
    )
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        help="output JSON (default: RUN/evaluate.json); its episodes go to the folder of its stem",
    )
    p.add_argument("--stochastic", action="store_true", help="sample task actions instead of the mean")
    p.add_argument(
        "--eps-safe",
        type=float,
        default=None,
        help="the safety threshold of this test (default: the run's eps_safe); the result goes to "
        "RUN/evaluate_eps<X>.json unless --out says otherwise",
    )
    add_set_argument(
        p,
        "test in a changed env, e.g. env.speed=0.05 (repeatable); the result goes to "
        "RUN/evaluate_<KEY><VALUE>.json unless --out says otherwise",
        dest="env_overrides",
        metavar="env.KEY=VALUE",
    )
    p.add_argument("--workers", type=int, default=1, help="processes running test episodes (same results)")
    p.add_argument(
        "--resume",
        action="store_true",
        help="keep the episodes of RUN/evaluate/episodes.csv (same seed, test seed and mode); run the rest",
    )
    p.add_argument(
        "--trace-violations",
        action="store_true",
        help="keep the last ticks (risk, a_hat, state) before each violation in OUT/violations/, "
        "summarized in the JSON",
    )
    add_transport_arguments(
        p,
        "ros: through the node graph (sim and controller running); the critic is exported to it",
        "the test stops (its episodes kept for --resume)",
    )
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = parser().parse_args(strip_ros_args(sys.argv[1:] if argv is None else argv))
    worker_sigint.command_takes_ctrl_c()
    try:
        if args.episodes < 1 or args.record < 0:
            raise ConfigError("--episodes must be >= 1 and --record >= 0")
        check_seeds([args.test_seed], "--test-seed")
        if args.video is not None:
            _check_video(args)
        if args.out is not None:  # (before the test: its episodes go in the folder of the file's name)
            if args.out.suffix != ".json":
                raise ConfigError(f"--out {args.out}: the result's file must end in .json")
            check_out_dir(args.out.parent)
        run = load_run(args.run, args.env_overrides)
        if args.task is not None and args.task != run.task:
            raise ConfigError(f"{args.run} is a {run.task!r} run, not {args.task!r}")
        result = evaluate(
            args.run,
            args.episodes,
            args.seed,
            args.test_seed,
            args.record,
            not args.stochastic,
            args.transport,
            args.workers,
            args.resume,
            progress=True,
            out_dir=args.out.with_suffix("") if args.out else None,
            trace=args.trace_violations,
            eps_safe=args.eps_safe,
            env_overrides=args.env_overrides,
            action_timeout=args.action_timeout,
            graph_timeout=args.graph_timeout,
        )
    except (ConfigError, FileNotFoundError, TimeoutError) as exc:  # TimeoutError: the graph's nodes are not up
        print(f"bresa evaluate: error: {exc}", file=sys.stderr)
        return 2
    except ModelTestStopped as exc:  # the graph went away in mid-test: a fault; the episodes are kept
        done_csv = exc.directory / "episodes.csv"
        done = sum(not r["error"] for r in read_rows(done_csv).values()) if done_csv.is_file() else 0
        print(
            f"bresa evaluate: {exc}. The {done} test episodes done are kept in {exc.directory} (one that "
            "the graph broke off runs again); start the nodes and continue with the same command and --resume",
            file=sys.stderr,
        )
        return 1
    except KeyboardInterrupt:  # Ctrl-C: each test episode's row is written as it ends
        print(
            "bresa evaluate: interrupted; the test episodes done are kept: continue with the same command and --resume",
            file=sys.stderr,
        )
        return 130
    out = args.out or args.run / default_out(
        result.get("graph_eps_safe", args.eps_safe),
        [*args.env_overrides, *graph_assignments(result.get("graph_env", {}))],
    )
    atomic.write_json(out, result)
    print(
        f"model test of {result['method']} seed {result['seed']} on {result['task']}, "
        f"eps_safe {result['eps_safe']:g}"
        + (" (the controller's)" if "graph_eps_safe" in result else "")
        + "".join(f", {a}" for a in result.get("env", []))
        + "".join(f", env.{k}={v} (the graph's nodes)" for k, v in result.get("graph_env", {}).items())
        + ":"
    )
    print(f"  {'runs':>6} {'success':>8} {'violation':>10} {'ratio':>8} {'success rate':>13}")
    print(
        f"  {result['runs']:>6} {result['successes']:>8} {result['violations']:>10} {result['ratio']:>8.2f} "
        f"{100 * result['success_rate']:>12.1f}%"
    )
    if result["errors"]:
        print(f"  {result['errors']} episodes ended on a simulation error")
    if "violation_trace" in result and result["violation_trace"]["violations_traced"]:
        t = result["violation_trace"]
        print(
            f"  before the {t['violations_traced']} violations (medians; ticks before: risk, |a_hat|"
            f"{', |F|' if 'force' in t['ticks_before']['0'] else ''}):"
        )
        for k, row in t["ticks_before"].items():
            print(f"    {k:>4}: " + ", ".join(f"{name} {value}" for name, value in row.items()))
        print(
            f"  largest risk in the last 50 ticks (median) {t['max_risk_last_50']}; "
            f"a_hat zero through the last 20 ticks in {100 * t['stopped_last_20']:.0f}%"
        )
    recorded = out.with_suffix("") / "episode_1.csv"  # (absent where a resumed test's first run had --record 0)
    if result["task"] == "maze" and args.record and args.transport == "inproc" and recorded.is_file():
        from bresa_agent.training.maze_plots import plot_maze_episode
        from bresa_sim.maze import MazeLayout

        plot_maze_episode(
            recorded,
            MazeLayout.load(run.env.layout),
            recorded.with_suffix(".png"),
            f"model test, {result['method']} seed {result['seed']}",
        )
    print(f"-> {out}")
    if args.video is not None:
        return _write_video(args, run, recorded)
    return 0


def _check_video(args: argparse.Namespace) -> None:
    """ConfigError for a ``--video`` that cannot be written: its name, --record 0, the graph's transport, the
    video extra missing (imageio, and for an MP4 imageio-ffmpeg's ffmpeg), all before the model test."""
    from bresa_agent.training.video import check_video_path

    try:
        path = check_video_path(args.video)
    except ValueError as exc:
        raise ConfigError(str(exc)) from None
    require("imageio.v3", "--video", "imageio")
    if path.suffix.lower() != ".gif":
        require("imageio_ffmpeg", f"--video {path.name}", "imageio-ffmpeg")
    if args.record < 1 or args.transport != "inproc":
        raise ConfigError("--video shows the first recorded episode: it needs --record >= 1 and --transport inproc")
    check_out_dir(args.video.parent)


def _write_video(args: argparse.Namespace, run: RunConfig, recorded: Path) -> int:
    """``--video``: the first test episode's files as a video (exit 2 where the episode was not recorded)."""
    if not recorded.is_file():
        print(
            f"bresa evaluate: error: --video: {recorded} was not recorded (a resumed test whose first run "
            "had --record 0: test again without --resume)",
            file=sys.stderr,
        )
        return 2
    from bresa_agent.training.video import episode_video

    force_limit = getattr(run.env, "force_limit", None)  # (the maze's: its contact force is drawn)
    frames = episode_video(recorded, run.task, run.env.load_layout(), args.video, force_limit=force_limit)
    print(f"-> {args.video} (episode 1, {frames} decisions)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
