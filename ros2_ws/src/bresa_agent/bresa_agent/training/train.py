"""``bresa train`` / ``ros2 run bresa_agent train``: train Bresa or the baseline over several seeds.

Seeds run in parallel worker processes, each reporting to one progress bar; the run directory gets
``config.yaml`` (the resolved config), ``seed_<k>/`` per seed, ``summary.json`` and the plots.

Ctrl-C (SIGINT to the command, or to its process group) stops every seed; each keeps its last checkpoint
(written every ``checkpoint_every`` episodes), ``summary.json`` holds the seeds that had finished and
names the interrupted ones, and the command says how to resume (``--resume``) and exits 130. A second
Ctrl-C terminates the seeds' processes (their checkpoints are written atomically) and exits 130.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import multiprocessing as mp
import os
import sys
import time
import traceback
from concurrent.futures import CancelledError, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from multiprocessing.managers import SyncManager
from pathlib import Path
from typing import Any, Sequence

import yaml

from bresa_agent import atomic, worker_sigint
from bresa_agent.cli import add_set_argument, add_transport_arguments, strip_ros_args
from bresa_agent.config import (
    METHODS,
    TASK_ENV_CONFIGS,
    ConfigError,
    RunConfig,
    check_files,
    check_seeds,
    config_mapping,
    load_run_config,
    load_saved_run,
)
from bresa_agent.out_dir import begin_run_dir, check_layout, check_out_dir, config_differences, keep_saved
from bresa_agent.overrides import sets_key
from bresa_agent.training.jobs import CtrlC, Interrupted, Reinterrupt, interrupt_children, terminate_children
from bresa_agent.training.run_records import read_record
from bresa_agent.yaml_values import has_dotted
from bresa_msgs_py.archive import archive_damage
from bresa_sim.cmdp import EpisodeNotStarted


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="bresa train", description=__doc__.splitlines()[0])
    p.add_argument("--task", required=True, choices=tuple(TASK_ENV_CONFIGS), help="the task")
    p.add_argument("--method", required=True, choices=METHODS, help="Bresa (the reflex) or the baseline (Eq. 1)")
    p.add_argument("--seeds", type=int, nargs="+", default=[0], help="seeds to train (default: 0)")
    p.add_argument("--episodes", type=int, default=None, help="episodes per seed (default: the config's)")
    p.add_argument("--out", type=Path, required=True, help="run directory")
    p.add_argument("--config", type=Path, default=None, help="YAML overriding the task defaults")
    add_set_argument(p, "override one config value, e.g. agent.eps_safe=0.4 (repeatable)")
    p.add_argument("--resume", action="store_true", help="continue the run in --out from its checkpoints")
    p.add_argument("--workers", type=int, default=None, help="parallel seeds (default: one per core)")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    add_transport_arguments(
        p,
        "inproc: the env in this process (default, fast); ros: the maze through the node graph "
        "(sim and controller nodes running, e.g. `bresa launch maze`), one seed",
        "training stops, checkpointed (continue with --resume)",
    )
    p.add_argument(
        "--offline-dir",
        type=Path,
        default=None,
        help="cache of the shared offline dataset (offline.seed set); default OUT/offline. Give two "
        "runs the same directory to collect it once",
    )
    return p


def resolve(args: argparse.Namespace) -> RunConfig:
    """The run's config; on --resume the saved one, which the flags must not contradict, except for a larger
    --episodes: the seeds train on from their last checkpoints to it (as the paper trained its best maze
    seed on to 1500 episodes for the real arm). Without --episodes a resumed run keeps its own count."""
    run = load_run_config(args.task, args.method, args.config, args.overrides, args.episodes)
    check_files(run)
    if args.out.exists() and not args.out.is_dir():
        raise ConfigError(f"--out {args.out} is a file, not a run directory")
    check_out_dir(args.out)
    if args.offline_dir is not None:
        check_out_dir(args.offline_dir, "--offline-dir")
    saved = args.out / "config.yaml"
    if saved.is_file():
        if not args.resume:
            raise ConfigError(f"{args.out} already holds a run; pass --resume to continue it or choose another --out")
        previous = load_saved_run(saved)
        run = keep_saved(previous, run, lambda key: _given(args, key) is not None)
        given = "--episodes" if args.episodes is not None else _given(args, "episodes")
        if not given:
            run = dataclasses.replace(run, episodes=previous.episodes)
        if dataclasses.replace(previous, episodes=run.episodes) != run:
            differ = [k for k in config_differences(previous, run) if k != "episodes"]
            raise ConfigError(
                f"the config differs from the run being resumed in {saved}: {', '.join(differ)}; "
                "--set them as the run has them, or train into another --out"
            )
        if run.episodes < previous.episodes:
            raise ConfigError(
                f"episodes {run.episodes} ({given}): the run in {args.out} trains to "
                f"{previous.episodes}; a resumed run trains on to as many or more "
                f"(--episodes {previous.episodes} or above)"
            )
        check_layout(run, args.out, "the run", "train into another --out")
        _earlier_summary(args.out)  # a damaged one: exit 2 now, not after the training
        _check_checkpoints(args.out, args.seeds)  # likewise
    check_seeds(args.seeds)
    if args.workers is not None and args.workers < 1:
        raise ConfigError(f"--workers must be >= 1, got {args.workers}")
    return run


def _earlier_summary(out: Path) -> dict[str, Any]:
    """``out/summary.json`` of an earlier call ({} if none); ConfigError naming it if it is damaged."""
    path = out / "summary.json"
    summary = read_record(path, json.loads) if path.is_file() else {}
    if not isinstance(summary, dict) or not isinstance(summary.get("runs", []), list):
        raise ConfigError(f"{path} is not a run's summary; move it away (or choose another --out)")
    return summary


def _check_checkpoints(out: Path, seeds: Sequence[int]) -> None:
    """ConfigError naming a seed's checkpoint that is not the whole archive it was written as (truncated, or
    bytes changed since: ``seed_run.check_checkpoint``'s check, here without importing torch)."""
    for seed in seeds:
        path = out / f"seed_{seed}" / "checkpoint.pt"
        why = archive_damage(path) if path.is_file() else None
        if why is not None:
            raise ConfigError(f"checkpoint {path} is damaged ({why}); move it away to train the seed from the start")


def _given(args: argparse.Namespace, key: str) -> str | None:
    """Where the command sets the dotted ``key``: a --set or its --config file (the episodes there are a
    count the resumed run trains on to, as --episodes'); None: the resumed run keeps its own value."""
    if any(sets_key(o, key) for o in args.overrides):
        return "--set"
    if args.config is not None:
        params = config_mapping(yaml.safe_load(Path(args.config).read_text()), str(args.config))
        if has_dotted(params, key) or has_dotted(params.get(args.method) or {}, key):
            return f"--config {args.config}"
    return None


def _worker(
    run: RunConfig, seed: int, seed_dir: str, resume: bool, queue, offline_dir: str | None = None
) -> dict[str, Any]:
    from bresa_agent.runtime import single_thread_cpu
    from bresa_agent.training.seed_run import train_seed

    with worker_sigint.job(f"seed {seed}"):
        single_thread_cpu()
        return train_seed(
            run,
            seed,
            Path(seed_dir),
            resume,
            progress=queue.put if queue is not None else None,
            offline_dir=Path(offline_dir) if offline_dir else None,
        )


class ProgressBars:
    """One tqdm bar per seed, fed by the workers' messages."""

    def __init__(self, seeds: Sequence[int], episodes: int, method: str):
        from tqdm import tqdm

        self.bars = {
            s: tqdm(total=episodes, desc=f"{method} seed {s}", position=i, leave=True, dynamic_ncols=True)
            for i, s in enumerate(seeds)
        }

    def update(self, msg: dict[str, Any]) -> None:
        bar = self.bars[msg["seed"]]
        if msg["phase"] != "train":
            bar.set_postfix_str(msg["phase"])
            return
        bar.n = msg["episode"]
        bar.set_postfix(successes=msg["success"], violations=msg["violation"], reflexes=msg["reflexes"], refresh=False)
        bar.refresh()

    def close(self) -> None:
        for bar in self.bars.values():
            bar.close()


def train(
    run: RunConfig,
    seeds: Sequence[int],
    out: Path,
    resume: bool = False,
    workers: int | None = None,
    plots: bool = True,
    show_progress: bool = True,
    offline_dir: Path | None = None,
) -> dict[str, Any]:
    begin_run_dir(run, out)
    workers = workers or min(len(seeds), os.cpu_count() or 1)
    ctx = mp.get_context("spawn")
    manager = SyncManager(ctx=ctx)
    manager.start(worker_sigint.die_with_parent)
    queue = manager.Queue()
    bars = ProgressBars(seeds, run.episodes, run.method) if show_progress else None
    results: dict[int, dict[str, Any]] = {}
    failures: dict[int, str] = {}
    interrupted: list[int] = []
    ctrl_c = CtrlC()
    reinterrupt = Reinterrupt()
    pool: ProcessPoolExecutor | None = None
    try:
        ctrl_c.install()
        pool = ProcessPoolExecutor(
            max_workers=workers, mp_context=worker_sigint.spawn_context(), initializer=worker_sigint.install
        )
        futures = {
            pool.submit(
                _worker, run, s, str(out / f"seed_{s}"), resume, queue, str(offline_dir) if offline_dir else None
            ): s
            for s in seeds
        }
        pending = set(futures)
        cancelled = False
        while pending:
            if ctrl_c.at is not None and not cancelled:
                for f in pending:
                    f.cancel()  # the seeds not started yet
                cancelled = True
            _drain(queue, bars)
            done = [f for f in pending if f.done()]
            for f in done:
                pending.discard(f)
                _collect(f, futures[f], results, failures, interrupted, ctrl_c.at is not None)
            if ctrl_c.at is not None and pending:  # the SIGINT may have reached this process only
                if reinterrupt.due(ctrl_c.at):
                    interrupt_children()  # (the queue's manager ignores it)
            if pending:
                time.sleep(0.2)
        _drain(queue, bars)
    except KeyboardInterrupt:  # the second Ctrl-C: stop the seeds now
        terminate_children()
        raise
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)
        ctrl_c.restore()
        if bars:
            bars.close()
        manager.shutdown()
    runs = [results[s] for s in seeds if s in results]
    behind: list[int] = []
    if resume and (out / "summary.json").is_file():  # seeds that an earlier call finished here stay in it
        runs, behind = _with_earlier(out, run, seeds, runs)
    summary = _write_summary(out, run, runs, failures, interrupted, behind)
    if plots and runs and "interrupted" not in summary:
        from bresa_agent.training.plots import plot_run

        plot_run(out, run)
    return summary


def _drain(queue, bars: ProgressBars | None) -> None:
    """The seeds' progress messages so far, onto their bars (read and dropped without bars)."""
    while not queue.empty():
        msg = queue.get()
        if bars:
            bars.update(msg)


def _write_summary(
    out: Path,
    run: RunConfig,
    runs: list[dict[str, Any]],
    failures: dict[int, str],
    interrupted: list[int],
    behind: list[int],
) -> dict[str, Any]:
    """``out/summary.json``: the finished seeds' rows and means, and which seeds failed, were interrupted
    (every seed ended in one of the three) or are behind."""
    summary = {
        "task": run.task,
        "method": run.method,
        "episodes": run.episodes,
        "runs": runs,
        "mean_successes": _mean(r["successes"] for r in runs),
        "mean_violations": _mean(r["violations"] for r in runs),
    }
    if failures:
        summary["failed"] = {str(s): why for s, why in failures.items()}
    if interrupted:
        summary["interrupted"] = sorted(interrupted)
    if behind:
        summary["behind"] = behind
    try:
        atomic.write_json(out / "summary.json", summary)
    except atomic.WriteFailed:  # (the command says why each seed failed before it says this)
        for seed, why in failures.items():
            print(f"seed {seed} failed: {why}", file=sys.stderr)
        raise
    return summary


def _collect(
    future,
    seed: int,
    results: dict[int, dict[str, Any]],
    failures: dict[int, str],
    interrupted: list[int],
    ctrl_c: bool,
) -> None:
    """A seed's finished future into ``results``, ``failures`` or ``interrupted`` (``ctrl_c``: a Ctrl-C came)."""
    try:
        results[seed] = future.result()
    except (Interrupted, KeyboardInterrupt, CancelledError):
        interrupted.append(seed)
    except BrokenProcessPool:  # a worker killed by Ctrl-C between two seeds, or killed (out of memory)
        if not ctrl_c:  # every seed in the pool ends so: each failed, resumable
            failures[seed] = "its worker process died (killed, or out of memory): rerun with --resume"
            print(f"seed {seed} failed: {failures[seed]}", file=sys.stderr)
        else:
            interrupted.append(seed)
    except atomic.WriteFailed as exc:  # the disk full, read-only: one line naming the file
        failures[seed] = str(exc)
    except Exception as exc:  # one seed failing does not stop the others
        from bresa_agent.training.seed_run import (
            DamagedCheckpoint,  # (loaded already: the seed's exception came from it)
        )

        if isinstance(exc, DamagedCheckpoint):  # one line naming the file and what to do
            failures[seed] = str(exc)
            return
        failures[seed] = f"{type(exc).__name__}: {exc}"
        traceback.print_exception(exc, file=sys.stderr)


def _with_earlier(
    out: Path, run: RunConfig, seeds: Sequence[int], runs: list[dict[str, Any]]
) -> tuple[list[dict[str, Any]], list[int]]:
    """``runs`` with the seeds an earlier call finished in ``out``, and the seeds still behind: those an
    earlier call left interrupted, failed or trained to another count, not run now (said on stderr)."""
    summary = _earlier_summary(out)
    earlier = [r for r in summary.get("runs", []) if r.get("seed") not in seeds]
    behind = sorted(r["seed"] for r in earlier if r.get("episodes") != run.episodes)  # trained to another count
    runs = sorted([r for r in earlier if r["seed"] not in behind] + runs, key=lambda r: r["seed"])
    unfinished = {
        int(s) for s in [*summary.get("interrupted", []), *summary.get("failed", {}), *summary.get("behind", [])]
    }
    behind = sorted(set(behind) | (unfinished - set(seeds) - {r["seed"] for r in runs}))
    if behind:
        print(
            f"seeds {behind} of {out} have not trained to {run.episodes} episodes: resume them too "
            f"(--seeds ... {' '.join(map(str, behind))}) to count them in summary.json",
            file=sys.stderr,
        )
    return runs, behind


def _mean(values) -> float:
    values = list(values)
    return round(sum(values) / len(values), 4) if values else 0.0


def main(argv: Sequence[str] | None = None) -> int:
    args = parser().parse_args(strip_ros_args(sys.argv[1:] if argv is None else argv))
    worker_sigint.command_takes_ctrl_c()
    try:
        run = resolve(args)
    except ConfigError as exc:
        print(f"bresa train: error: {exc}", file=sys.stderr)
        return 2
    if args.transport == "ros":
        if run.task != "maze" or len(args.seeds) != 1:
            print("bresa train: error: --transport ros trains the maze task, one seed", file=sys.stderr)
            return 2
        from bresa_agent.training.graph_train import train_over_graph  # (rclpy: only for this transport)

        try:
            summary = train_over_graph(
                run, args.seeds[0], args.out, args.resume, args.offline_dir, args.action_timeout, args.graph_timeout
            )
        except (ConfigError, TimeoutError) as exc:  # TimeoutError: the nodes did not come up
            print(f"bresa train: error: {exc}", file=sys.stderr)
            return 2
        except EpisodeNotStarted as exc:  # the graph went away in mid-run (GraphLost): a fault, not bad input
            rows = args.out / f"seed_{args.seeds[0]}" / "episodes.csv"
            done = max(len(rows.read_text().splitlines()) - 1, 0) if rows.is_file() else 0
            print(
                f"bresa train: {exc}. Stopped after {done} episodes, checkpointed in {rows.parent}; "
                "start the nodes and continue with the same command and --resume",
                file=sys.stderr,
            )
            return 1
        except KeyboardInterrupt:  # Ctrl-C (the launcher's SIGINT): the last checkpoint is where a resume starts
            seed_dir = args.out / f"seed_{args.seeds[0]}"
            every = run.checkpoint_every
            print(
                "bresa train: interrupted; "
                + (
                    f"continue from the last checkpoint in {seed_dir} (written every {every} episodes) with the same "
                    "command and --resume"
                    if (seed_dir / "checkpoint.pt").is_file()
                    else f"no checkpoint yet (the first after {every} episodes): a rerun starts over"
                ),
                file=sys.stderr,
            )
            return 130
    else:
        try:
            summary = train(
                run,
                args.seeds,
                args.out,
                args.resume,
                args.workers,
                plots=not args.no_plots,
                offline_dir=args.offline_dir,
            )
        except ConfigError as exc:  # --out not writable after all
            print(f"bresa train: error: {exc}", file=sys.stderr)
            return 2
        except KeyboardInterrupt:  # the second Ctrl-C
            print(
                "bresa train: interrupted again: not waiting for the seeds; continue from their last "
                "checkpoints with the same command and --resume",
                file=sys.stderr,
            )
            return 130
        if summary.get("interrupted"):
            done = [r["seed"] for r in summary["runs"]]
            print(
                f"bresa train: interrupted: seeds {summary['interrupted']} stopped at their last checkpoint"
                f"{f', seeds {done} had finished' if done else ''}; continue with the same command and --resume",
                file=sys.stderr,
            )
            return 130
    print(
        f"{run.method} on {run.task}: mean successes {summary['mean_successes']}, "
        f"mean violations {summary['mean_violations']} over {len(summary['runs'])} seeds -> {args.out}/summary.json"
    )
    for seed, why in summary.get("failed", {}).items():
        print(f"seed {seed} failed: {why}", file=sys.stderr)
    return 1 if summary.get("failed") else 0


if __name__ == "__main__":
    sys.exit(main())
