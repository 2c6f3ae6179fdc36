"""``bresa study CONFIG --out DIR``: one experiment of the paper's evaluation, every job of it, resumable.

CONFIG is a study file (a path, or a shipped name such as ``nav_main``, see ``config/studies``). Each
(setting, method, seed) is one independent job that writes ``DIR/<setting>/<method>/seed_<k>/``; each
(setting, method) gets the ``config.yaml`` and ``summary.json`` of a ``bresa train`` run, so
``bresa compare``, ``bresa evaluate`` and ``bresa report`` read them. Jobs run on a spawn process pool
(``--workers``) or as Ray tasks (``--ray``); a setting that lists its own ``methods`` has jobs (and folders)
of those only; finished jobs are skipped on a rerun, a job that raises is
retried once, and the others go on. ``DIR/study.json`` lists every job with its status and wall time.
Ctrl-C (SIGINT to the command, or to its process group) starts no more jobs and stops the running ones at
their last checkpoint; the rerun resumes them. A second Ctrl-C stops them at once (workers terminated).
Exit status: 0 all jobs done, 1 a job failed twice, 2 bad input (nothing was started or written),
130 interrupted. ``--seeds K ...`` trains a subset of the study's seeds now, ``--settings NAME ...`` a
subset of its settings (a sweep's values), ``--methods M ...`` one of the two methods; the rest (and the
model tests) wait for a later run of the same command. With ``perturbation_test`` in the study, each model
test runs again per push force (``evaluate_push_force<F>.json``, summed up in ``perturbation.json``).

``--results results/<study>`` exports each finished job's small files there (``bresa results export``) and
``--commit`` commits that folder after each export, so a long study keeps its finished seeds in the
repository. A study resumed on a fresh ``--out`` (another machine, a fresh clone) takes the seeds of that
folder as finished, copies them in, and trains none of them again, except the one the model test needs:
the folder holds no checkpoint, so where the best seed's is missing the study says so and trains that
seed again first (seeded: the same episodes, on the same floating point), then runs the tests.

This module is the command and its run; the parts are ``study_plan`` (which jobs, in what order),
``study_runner`` (running them: backends, retries, Ctrl-C, progress), ``study_outputs`` (the files a study
writes and reads back) and ``study_commit`` (``--results`` and ``--commit``).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path
from typing import Any, Sequence

from bresa_agent import atomic, worker_sigint
from bresa_agent.cli import add_set_argument, strip_ros_args
from bresa_agent.config import METHODS, ConfigError
from bresa_agent.experiments.results_export import code_version
from bresa_agent.experiments.study_commit import ResultsFolder
from bresa_agent.experiments.study_config import Study, load_study
from bresa_agent.experiments.study_outputs import StudyGroup, check_out, read_before
from bresa_agent.experiments.study_runner import StudyRunner
from bresa_agent.training.jobs import PoolBackend, RayBackend
from bresa_agent.training.run_records import TIMING_KEYS


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="bresa study", description=__doc__.splitlines()[0])
    p.add_argument("config", help="a study YAML, or the name of a shipped one (nav_main, nav_sigma, smoke, ...)")
    p.add_argument("--out", type=Path, required=True, help="study directory (rerun with the same one to resume)")
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        help="parallel jobs (default: one per core; with --ray: the cluster's CPUs)",
    )
    p.add_argument(
        "--ray",
        default=None,
        metavar="ADDRESS",
        help="run the jobs as Ray tasks: local (start a Ray instance here), auto (this machine's "
        "cluster), host:port or ray://host:port",
    )
    add_set_argument(p, "override one config value in every job, after the study's own (repeatable)")
    p.add_argument(
        "--seeds",
        type=int,
        nargs="+",
        default=None,
        metavar="K",
        help="train only these of the study's seeds now; the others wait for a later run, and so "
        "does the model test (default: every seed)",
    )
    p.add_argument(
        "--settings",
        nargs="+",
        default=None,
        metavar="NAME",
        help="train only these of the study's settings now (e.g. sigma_0.04); the others wait for a "
        "later run (default: every setting)",
    )
    p.add_argument(
        "--methods",
        nargs="+",
        default=None,
        metavar="METHOD",
        choices=METHODS,
        help="train only these of the study's methods now (bresa, baseline); the others wait for a "
        "later run (default: every method)",
    )
    p.add_argument("--plots", action="store_true", help="also write each run's learning curves, as bresa train does")
    p.add_argument(
        "--results",
        type=Path,
        default=None,
        metavar="DIR",
        help="export each finished job's small files into DIR (results/<study>: `bresa results export`), "
        "and count the seeds DIR holds as finished (a resume on another machine or clone)",
    )
    p.add_argument(
        "--commit", action="store_true", help="with --results: git-commit DIR after each export (that folder only)"
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    return p


def _chosen(flag: str, given: Sequence | None, allowed: Sequence) -> set:
    """What ``--<flag>`` chose: ``given`` (each once, and of ``allowed``, else ConfigError) or, when None, all."""
    if given is not None and (not given or not set(given) <= set(allowed) or len(set(given)) != len(given)):
        raise ConfigError(f"--{flag} {list(given)}: each once, and of the study's {flag} {list(allowed)}")
    return set(allowed if given is None else given)


def run_study(
    study: Study,
    out: Path,
    workers: int | None = None,
    ray: str | None = None,
    show_progress: bool = True,
    plots: bool = False,
    seeds: Sequence[int] | None = None,
    settings: Sequence[str] | None = None,
    methods: Sequence[str] | None = None,
    results: Path | None = None,
    commit: bool = False,
) -> dict[str, Any]:
    """Run every unfinished job of ``study`` into ``out`` (of ``seeds``, ``settings`` and ``methods`` only, when given:
    the other jobs and their model tests wait for a later run); returns the study record (also
    ``out/study.json``). ``results``: export each finished job there, take its finished seeds (``ResultsFolder``);
    ``commit``: commit each export.
    Raises ConfigError before writing anything when the output holds other configs or Ray is unreachable."""
    started, t_started = time.perf_counter(), time.time()
    out = Path(out)
    chosen = (
        _chosen("seeds", seeds, study.seeds),
        _chosen("settings", settings, [s.name for s in study.settings]),
        _chosen("methods", methods, study.methods),
    )
    if commit and results is None:
        raise ConfigError("--commit commits the --results folder: give --results DIR")
    check_out(study, out)
    groups = {(s.name, m): StudyGroup(study, s, m, out) for s in study.settings for m in study.methods_of(s)}
    for g in groups.values():
        g.check_config()
    if workers is not None and workers < 1:
        raise ConfigError(f"--workers must be >= 1, got {workers}")
    before = read_before(out)
    keeper = ResultsFolder(study, results, commit, out) if results is not None else None
    if keeper:
        keeper.check(groups)
    backend = RayBackend(ray, workers) if ray else PoolBackend(workers or os.cpu_count() or 1)
    if keeper:
        before = keeper.take(groups, before)
    code = keeper.code if keeper else code_version()
    runner = StudyRunner(study, out, groups, backend, before, chosen, keeper, code)
    runner.plan()
    runner.run(show_progress)
    if plots:
        from bresa_agent.training.plots import plot_run

        for g in groups.values():
            if g.rows:
                plot_run(g.dir, g.run)
    record = runner.record(started, t_started, code)
    atomic.write_json(out / "study.json", record)
    if keeper:
        keeper.keep("the study's record", runner.say)
    return record


def main(argv: Sequence[str] | None = None) -> int:
    args = parser().parse_args(strip_ros_args(sys.argv[1:] if argv is None else argv))
    worker_sigint.command_takes_ctrl_c()
    try:
        study = load_study(args.config, tuple(args.overrides))
        record = run_study(
            study,
            args.out,
            args.workers,
            args.ray,
            show_progress=not args.quiet,
            plots=args.plots,
            seeds=args.seeds,
            settings=args.settings,
            methods=args.methods,
            results=args.results,
            commit=args.commit,
        )
    except ConfigError as exc:
        print(f"bresa study: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # the second Ctrl-C
        print(
            "bresa study: interrupted again: not waiting for the running jobs; the same command resumes the "
            "study from their last checkpoints",
            file=sys.stderr,
        )
        return 130
    n_jobs = len(record["jobs"])
    stopped = sum(r["status"] == "interrupted" for r in record["jobs"])
    print(
        f"study {study.name}: {n_jobs} jobs ({record['ran'] - record['failed'] - stopped} run, "
        f"{record['skipped']} skipped, {record['failed']} failed{f', {stopped} interrupted' if stopped else ''}) "
        f"on {record['backend']} x{record['workers']} in {record['wall_s']:.1f} s -> {args.out}/study.json"
    )
    if record["deferred"]:
        print(
            f"  {record['deferred']} training jobs of the other seeds, settings or methods (and their model tests) "
            f"left for a later run: the same command without --seeds, --settings or --methods runs them"
        )
    for r in record["jobs"]:
        if r["status"] == "done":
            parts = ", ".join(f"{k.split('_')[0]} {r[k]:.0f} s" for k in TIMING_KEYS if k in r)
            print(f"  {r['job']:<40} {r['job_wall_s']:>8.1f} s" + (f"  ({parts})" if parts else ""))
        elif r["status"] == "failed":
            print(f"  {r['job']:<40} FAILED after {r['attempts']} attempts: {r['error']}", file=sys.stderr)
    if record["interrupted"]:
        print(
            f"bresa study: interrupted: {stopped} running jobs stopped at their last checkpoint, "
            f"{record['not_started']} not started; the same command resumes the study",
            file=sys.stderr,
        )
        return 130
    return 1 if record["failed"] else 0


if __name__ == "__main__":
    sys.exit(main())
