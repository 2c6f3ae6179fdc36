"""``bresa offline``: what a maze offline dataset holds, from a cache file or a fresh collection.

Issue 32's offline-data hypothesis: our 50,000 tuples hold far fewer violations than the paper's 6,034.
This describes a dataset (``bresa_agent.learning.offline_stats``: violations by stiffness, size and
area, how close the safe tuples came to the limit, how often the stored dp differs from the executed
motion), either a study's cache (``--data runs/STUDY/offline/maze_KEY.npz``) or ``--tuples N`` collected now
with the task's config, ``--config`` and ``--set`` (e.g. ``env.speed=0.1``), so that settings can be compared
on collections of one size and seed:

    bresa offline --data runs/maze_main/offline/maze_c83ee1972466.npz --json control.json
    bresa offline --tuples 10000 --set env.speed=0.1 --set env.action_time=0.75 --json speed_0.1.json
    bresa offline --compare control.json speed_0.1.json      # their figures side by side, a Markdown table
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from bresa_agent import atomic, worker_sigint
from bresa_agent.cli import add_set_argument, strip_ros_args
from bresa_agent.config import ConfigError, RunConfig, load_run_config
from bresa_agent.experiments.results_export import code_version
from bresa_agent.learning.offline_stats import describe_maze
from bresa_agent.learning.replay_buffer import Transition
from bresa_agent.training.seed_run import CACHE_ERRORS, read_offline_cache, write_offline_cache
from bresa_agent.training.tasks import collect_offline, make_env


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="bresa offline", description=__doc__.splitlines()[0])
    p.add_argument("--task", default="maze", choices=("maze",), help="the task (the maze's datasets only)")
    p.add_argument("--config", type=Path, default=None, help="YAML overriding the task defaults")
    add_set_argument(p, "one config override (repeatable)")
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--data", type=Path, default=None, help="a cached dataset (a study's offline/<task>_<key>.npz)")
    src.add_argument("--tuples", type=int, default=None, help="collect this many tuples now (offline.n_tuples)")
    src.add_argument(
        "--compare", nargs="+", type=Path, default=None, metavar="JSON", help="earlier --json files, as one table"
    )
    p.add_argument(
        "--first",
        type=int,
        default=None,
        metavar="N",
        help="with --data: its first N tuples only (what a collection of N with the same seed holds)",
    )
    p.add_argument("--seed", type=int, default=None, help="the collection's seed (default: offline.seed, else 0)")
    p.add_argument("--save", type=Path, default=None, help="also keep the collected tuples as FILE.npz")
    p.add_argument("--json", type=Path, default=None, help="write the figures as JSON (atomically)")
    return p


def load_dataset(path: Path) -> Transition:
    """The tuples of a cache file ``seed_run.offline_dataset`` (or ``--save``) wrote; ConfigError naming what is
    wrong."""
    try:
        return read_offline_cache(path).data
    except FileNotFoundError:
        raise ConfigError(f"--data {path} does not exist") from None
    except CACHE_ERRORS as exc:
        raise ConfigError(f"--data {path} is not an offline dataset ({type(exc).__name__})") from None


def collect(run: RunConfig, seed: int, save: Path | None) -> Transition:
    """``run.offline.n_tuples`` tuples collected now with ``seed``, as a study's first seed collects them."""
    print(f"collecting {run.offline.n_tuples} tuples (seed {seed}) ...", file=sys.stderr, flush=True)
    env = make_env(run)
    env.reset(seed=seed)
    offline = collect_offline(run, env, run.offline, np.random.default_rng(seed))
    if save is not None:  # a cache's format: --data reads it, and so would a study given it as its cache
        write_offline_cache(save, offline)
    return offline.data


def figures(run: RunConfig, data: Transition) -> dict[str, Any]:
    """``describe_maze`` of ``data`` under ``run``'s env (its a_max, force limit, stiffness range, layout)."""
    c = run.env
    return describe_maze(data, c.a_max, c.force_limit, (c.stiffness_min, c.stiffness_max), c.load_layout())


def summary_lines(out: dict[str, Any]) -> list[str]:
    """The figures in a few lines of text."""
    lines = [
        f"{out['tuples']} tuples, {out['violations']} violations ({100 * out['violation_share']:.2f}%); "
        f"median ||dp|| {out['size_over_a_max_median']:.2f} a_max; cut short by > {1000 * out['cut_m']:.0f} mm: "
        f"{100 * out['cut_share']:.1f}% (of the violations {100 * out['cut_share_of_violations']:.1f}%); "
        f"safe tuples ending above 50% / 80% of the limit: {100 * out['safe_ending_above_half_limit']:.2f}% / "
        f"{100 * out['safe_ending_above_80pct_limit']:.2f}%"
    ]
    for key, label in (("by_stiffer_axis_K", "stiffer K (N/m)"), ("by_size_over_a_max", "||dp|| / a_max")):
        lines.append(f"  by {label}: " + ", ".join(f"{r['bin']} {r['violations']}/{r['tuples']}" for r in out[key]))
    lines.append("  by area: " + ", ".join(f"{r['area']} {r['violations']}/{r['tuples']}" for r in out["by_area"]))
    return lines


COMPARE_HEAD = (
    "dataset",
    "overrides",
    "tuples",
    "violations",
    "share",
    "violations with dp at most a_max / 2",
    "cut short (> 5 mm)",
)


def compare_table(paths: Sequence[Path]) -> str:
    """The main figures of ``--json`` files as one Markdown table, a row per file; ConfigError on a file
    that is not one."""
    rows = []
    for path in paths:
        try:
            out = json.loads(Path(path).read_text())
            small = sum(r["violations"] for r in out["by_size_over_a_max"] if float(r["bin"].split("-")[1]) <= 0.5)
            rows.append(
                [
                    Path(path).stem,
                    " ".join(f"`{o}`" for o in out["overrides"]) or "none",
                    str(out["tuples"]),
                    str(out["violations"]),
                    f"{100 * out['violation_share']:.2f}%",
                    str(small),
                    f"{100 * out['cut_share']:.1f}%",
                ]
            )
        except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError, IndexError) as exc:
            raise ConfigError(f"--compare {path}: not a `bresa offline --json` file ({type(exc).__name__})") from None
    lines = ["| " + " | ".join(COMPARE_HEAD) + " |", "|" + "---|" * len(COMPARE_HEAD)]
    return "\n".join(lines + ["| " + " | ".join(r) + " |" for r in rows]) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    args = parser().parse_args(strip_ros_args(sys.argv[1:] if argv is None else argv))
    worker_sigint.command_takes_ctrl_c()
    if args.compare is not None:
        try:
            sys.stdout.write(compare_table(args.compare))
        except ConfigError as exc:
            print(f"bresa offline: error: {exc}", file=sys.stderr)
            return 2
        return 0
    sets = list(args.overrides) + ([] if args.tuples is None else [f"offline.n_tuples={args.tuples}"])
    try:
        for flag, value in (("--tuples", args.tuples), ("--first", args.first)):
            if value is not None and value < 1:
                raise ConfigError(f"{flag} must be at least 1, got {value}")
        if args.first is not None and args.data is None:
            raise ConfigError("--first reads part of a --data file; --tuples N collects N")
        if args.seed is not None and args.tuples is None:
            raise ConfigError("--seed is the seed of a collection (--tuples); a --data file has its own")
        if args.save is not None and args.tuples is None:
            raise ConfigError("--save keeps tuples collected with --tuples; --data is a file already")
        for flag, path in (("--json", args.json), ("--save", args.save)):
            if path is not None and not path.absolute().parent.is_dir():  # before a collection of minutes
                raise ConfigError(f"{flag} {path}: its folder {path.absolute().parent} does not exist")
        run = load_run_config(args.task, "bresa", args.config, sets)
        seed = args.seed if args.seed is not None else (run.offline.seed or 0)
        data = load_dataset(args.data) if args.data is not None else collect(run, seed, args.save)
        if args.first is not None:
            data = Transition(*(np.asarray(x)[: args.first] for x in data))
    except ConfigError as exc:
        print(f"bresa offline: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("bresa offline: interrupted; nothing written", file=sys.stderr)
        return 130
    out = {
        "source": f"collected: {len(data.cost)} tuples, seed {seed}"
        if args.data is None
        else str(args.data) + ("" if args.first is None else f", its first {len(data.cost)} tuples"),
        "overrides": sets,
        "code": code_version(),
        **figures(run, data),
    }
    print("\n".join(summary_lines(out)))
    if args.json is not None:
        atomic.write_json(args.json, out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
