"""``bresa tune --task nav --trials N --out DIR``: Optuna over gamma_safe, gamma_task, eps_safe and a_max.

The paper tuned the discounts by hand (Sec. IV-C.3) and names automated tuning as future work (Sec. V).
Each trial trains ``--seeds`` for ``--episodes`` episodes with the trial's values (the same jobs as
`bresa study`, on a spawn process pool) and scores the success-violation ratio of the mean successes
to the mean violations over the seeds (``run_records.ratio``, as `bresa compare` and `bresa report`).
Trials run in parallel (``--workers`` processes shared by the trials), the Optuna study lives in
``DIR/tune.db`` (SQLite, ``RDBStorage`` with a heartbeat) so a rerun resumes it up to ``--trials`` finished
trials, and the best values are written to ``DIR/best.yaml``, which ``bresa train --config`` takes.

A trial trains its seeds in chunks of ``--report-every`` episodes (each chunk resumes the seeds from their
checkpoints, so the result is the unchunked training's) and reports the ratio after each (``trial.report``):
Optuna's ``MedianPruner`` stops a trial whose learning curve falls below the median of the earlier trials'
at the same episode. A trial whose process died (SIGKILL, a lost machine) stops beating; once its heartbeat
is stale, Optuna's ``RetryHeartbeatStaleTrialCallback`` queues it again, and it trains on in its directory from its
seeds' checkpoints, as a trial stopped by Ctrl-C does.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import os
import re
import shlex
import sys
import threading
import time
import warnings
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any, Sequence

import yaml

from bresa_agent import atomic, worker_sigint
from bresa_agent.cli import add_set_argument, strip_ros_args
from bresa_agent.config import (
    METHODS,
    TASK_ENV_CONFIGS,
    ConfigError,
    RunConfig,
    check_files,
    check_seeds,
    load_run_config,
    load_saved_run,
    saved_run_text,
)
from bresa_agent.extras import require
from bresa_agent.out_dir import check_out_dir, keep_saved
from bresa_agent.overrides import override_key, sets_key
from bresa_agent.training.jobs import Interrupted, Job, interrupt_children, run_job
from bresa_agent.training.run_records import ratio

HEARTBEAT_S = 5.0
"""How often a running trial records its heartbeat in tune.db."""
GRACE_S = 15.0
"""A running trial whose heartbeat is older than this is stale: its process died, and it is queued again."""

SPACES: dict[str, dict[str, tuple[float, float, float]]] = {
    # parameter -> (low, high, step); the paper's values lie inside (Sec. IV-B, IV-C)
    "nav": {
        "agent.gamma_safe": (0.50, 0.95, 0.01),
        "agent.gamma_task": (0.85, 0.99, 0.01),
        "agent.eps_safe": (0.10, 0.60, 0.01),
        "env.a_max": (1.0, 4.0, 0.5),
    },
    "maze": {
        "agent.gamma_safe": (0.50, 0.95, 0.01),
        "agent.gamma_task": (0.85, 0.99, 0.01),
        "agent.eps_safe": (0.20, 0.70, 0.01),
        "env.a_max": (0.01, 0.05, 0.005),
    },
}


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="bresa tune", description=__doc__.splitlines()[0])
    p.add_argument("--task", required=True, choices=tuple(SPACES), help="the task")
    p.add_argument("--method", default="bresa", choices=METHODS, help="(default: bresa)")
    p.add_argument("--trials", type=int, required=True, help="finished trials to reach (a rerun resumes)")
    p.add_argument("--out", type=Path, required=True, help="tuning directory: tune.db, trials/, best.yaml")
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1], help="seeds of each trial (default: 0 1)")
    p.add_argument("--episodes", type=int, default=30, help="training episodes per seed and trial (default: 30)")
    p.add_argument("--workers", type=int, default=None, help="processes shared by the trials (default: one per core)")
    add_set_argument(p, "override one config value of every trial, e.g. env.horizon=200 (repeatable)")
    p.add_argument("--sampler-seed", type=int, default=0, help="seed of the TPE sampler (default: 0)")
    p.add_argument(
        "--report-every",
        type=int,
        default=None,
        metavar="N",
        help="report each trial's ratio every N episodes, for the pruner (default: a fifth of --episodes)",
    )
    p.add_argument(
        "--pruner",
        choices=("median", "none"),
        default="median",
        help="stop trials whose learning curve falls below the earlier trials' median (default: median)",
    )
    p.add_argument(
        "--startup-trials",
        type=int,
        default=5,
        metavar="N",
        help="trials that finish before the pruner stops any (default: 5)",
    )
    return p


def trial_config(
    task: str, method: str, overrides: Sequence[str], episodes: int, params: dict[str, float]
) -> RunConfig:
    return load_run_config(
        task, method, overrides=[*overrides, *(f"{k}={v!r}" for k, v in params.items())], episodes=episodes
    )


def trial_run(trial_dir: Path, run: RunConfig, overrides: Sequence[str]) -> RunConfig:
    """The run a trial trains in ``trial_dir``: ``run``, or where the directory holds a trial begun
    before (an interrupted one, resumed from its seeds' checkpoints), ``run`` with the ``KEPT_ON_RESUME``
    values that trial was saved with, unless ``overrides`` set them."""
    saved = Path(trial_dir) / "config.yaml"
    if not saved.is_file():
        return run
    return keep_saved(load_saved_run(saved), run, lambda key: any(sets_key(o, key) for o in overrides))


def best_yaml(task: str, params: dict[str, float]) -> dict[str, Any]:
    """The tuned values as a training config (plain YAML) that ``bresa train --config`` takes."""
    body: dict[str, Any] = {"task": task}
    for key, value in params.items():
        section, name = key.split(".")
        body.setdefault(section, {})[name] = round(value, 6)
    return body


def train_command(task: str, method: str, path: Path, overrides: Sequence[str], tuned: Sequence[str]) -> str:
    """A ``bresa train`` command that trains with ``path`` as the trials were scored: their ``--set``s, less
    those of the ``tuned`` keys (a trial's values replaced them, and a --set would replace the file's), into
    ``tuned/`` beside ``path``; the episodes and seeds are training's own (the config's, ``--seeds 0``)."""
    sets = "".join(f" --set {shlex.quote(o)}" for o in overrides if o.partition("=")[0].strip() not in tuned)
    out = shlex.quote(str(Path(path).parent / "tuned"))
    return f"bresa train --task {task} --method {method} --config {shlex.quote(str(path))} --out {out}{sets}"


def write_best(out: Path, task: str, method: str, best, args_info: dict[str, Any]) -> Path:
    path = out / "best.yaml"
    header = (
        f"# bresa tune: best of {args_info['finished']} finished trials (trial {best.number}), "
        f"{method} on {task}\n# objective: success-violation ratio {best.value:.4f} (mean successes "
        f"{best.user_attrs.get('mean_successes')}, mean violations {best.user_attrs.get('mean_violations')}) "
        f"over seeds {args_info['seeds']}, {args_info['episodes']} episodes\n"
        f"# tuned with --set {' '.join(args_info['overrides']) or '(none)'}; not stored here (a tuning's\n"
        f"# shortcuts, e.g. fewer pretraining steps, need not be training's): give them again to train\n"
        f"# as the trials were scored\n"
        f"# use: {train_command(task, method, path, args_info['overrides'], list(best.params))}\n"
    )
    atomic.write_text(path, header + yaml.safe_dump(best_yaml(task, best.params), sort_keys=False))
    run = load_run_config(task, method, config=path)  # best.yaml must load as a training config
    for key, value in best.params.items():
        section, name = key.split(".")
        if getattr(getattr(run, section), name) != round(value, 6):
            raise ConfigError(f"{path}: {key} loads as {getattr(getattr(run, section), name)}, not {value}")
    return path


def trial_dir_number(trial) -> int:
    """The number of the trial whose directory ``trial`` trains in: its own, or that of the interrupted
    trial it resumes (queued by ``resume_interrupted``, or by the heartbeat's ``RetryHeartbeatStaleTrialCallback``)."""
    import optuna

    if "resumes" in trial.user_attrs:
        return trial.user_attrs["resumes"]
    if isinstance(trial, optuna.Trial):  # a running trial: its record holds what the callback wrote
        trial = trial.study.get_trials(deepcopy=False)[trial.number]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        retried = optuna.storages.RetryHeartbeatStaleTrialCallback.retried_trial_number(trial)
    return trial.number if retried is None else retried


def fail_stale(study, wait_s: float) -> int:
    """Fail the trials left running by a process that died, once their heartbeat is stale (the storage's
    ``RetryHeartbeatStaleTrialCallback`` queues each again), waiting at most ``wait_s`` for their heartbeats to go
    stale; returns how many are still running then (another live process's)."""
    import optuna

    deadline = time.monotonic() + wait_s
    while True:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            optuna.storages.fail_stale_trials(study)
        running = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.RUNNING,))
        if not running or time.monotonic() >= deadline:
            return len(running)
        time.sleep(0.5)


def resume_interrupted(study, space: dict[str, Any]) -> None:
    """Queue again each trial that Ctrl-C stopped (failed, marked interrupted), with its values, to train on
    in its directory from its seeds' checkpoints; once, not again where a later trial already does so. (A
    trial whose process died is queued by the heartbeat's callback: ``fail_stale``.)"""
    import optuna

    trials = study.get_trials(deepcopy=False)
    for t in trials:
        left = t.state == optuna.trial.TrialState.FAIL and t.user_attrs.get("interrupted")
        taken = any(u.number > t.number and trial_dir_number(u) == trial_dir_number(t) for u in trials)
        if left and not taken and set(t.params) == set(space):
            study.enqueue_trial(t.params, user_attrs={"resumes": trial_dir_number(t)})


def chunk_ends(episodes: int, every: int, done: int = 0) -> list[int]:
    """The episodes after which a trial reports (every ``every``-th, and the last), past the ``done`` ones
    that its seeds trained before (a resumed trial); at least the last."""
    ends = [*range(every, episodes, every), episodes]
    return [e for e in ends if e > done] or [episodes]


def episodes_done(seed_dir: Path) -> int:
    """Episodes in a seed's ``episodes.csv`` (0 where there is none)."""
    path = seed_dir / "episodes.csv"
    if not path.is_file():
        return 0
    with open(path, newline="") as f:
        return max(0, sum(1 for _ in f) - 1)


def open_study(out: Path, name: str, sampler_seed: int):
    """The Optuna study ``name`` in ``out/tune.db``, made when new; ConfigError where ``out`` cannot hold
    it or holds another tuning run (one per directory: its trials/ and best.yaml are that run's)."""
    import optuna
    import sqlalchemy.exc

    check_out_dir(out)
    held = (out / "tune.db").is_file()
    try:
        out.mkdir(parents=True, exist_ok=True)
        warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)  # heartbeat's API
        storage = optuna.storages.RDBStorage(
            f"sqlite:///{out / 'tune.db'}",
            heartbeat_interval=HEARTBEAT_S,
            grace_period=GRACE_S,
            heartbeat_stale_trial_callback=optuna.storages.RetryHeartbeatStaleTrialCallback(
                max_retry=None, inherit_intermediate_values=True
            ),
        )
        if held:
            others = [n for n in optuna.get_all_study_names(storage) if n != name]
            if others:
                raise ConfigError(
                    f"{out} holds the tuning run {others[0]!r} (its trials/ and best.yaml), not "
                    f"{name!r}; choose another --out"
                )
        return optuna.create_study(
            storage=storage,
            study_name=name,
            direction="maximize",
            load_if_exists=True,
            sampler=optuna.samplers.TPESampler(seed=sampler_seed),
        )
    except sqlalchemy.exc.SQLAlchemyError as exc:
        raise ConfigError(f"{out / 'tune.db'} is not a tuning database ({str(exc).splitlines()[0]})") from None


class QuietInterrupts(logging.Filter):
    """Optuna logs a trial that its objective ended by an exception as failed, with the traceback; a trial
    stopped by Ctrl-C (its number in ``trials``) failed by no fault, and the command says it was interrupted
    and how to resume, so its two lines are left out (those of any other failure stay)."""

    LOGGER = "optuna.study._optimize"
    """The logger of Optuna's ``study.optimize``, which logs the failed trials."""

    def __init__(self, trials: set[int]) -> None:
        super().__init__()
        self.trials = trials

    def filter(self, record: logging.LogRecord) -> bool:
        failed = re.match(r"Trial (\d+) failed", record.getMessage())
        return not (failed and int(failed.group(1)) in self.trials)


class Objective:
    """One trial: its values, its seeds trained chunk by chunk in ``trials/trial_<n>``, the ratio reported
    after each chunk and the trial pruned where the pruner says so."""

    def __init__(self, args: argparse.Namespace, space: dict[str, tuple[float, float, float]], out: Path, pool):
        self.args, self.space, self.out, self.pool = args, space, out, pool
        self.every = args.report_every or max(1, args.episodes // 5)
        self.lock = threading.Lock()
        self.interrupted: set[int] = set()
        """The numbers of the trials that Ctrl-C stopped."""

    def __call__(self, trial) -> float:
        import optuna

        args = self.args
        params = {k: round(trial.suggest_float(k, lo, hi, step=st), 6) for k, (lo, hi, st) in self.space.items()}
        run = trial_config(args.task, args.method, args.overrides, args.episodes, params)
        trial_dir = self.out / "trials" / f"trial_{trial_dir_number(trial)}"  # (resumed: the interrupted one's)
        run = trial_run(trial_dir, run, args.overrides)
        atomic.write_text(trial_dir / "config.yaml", saved_run_text(run))
        t0 = time.perf_counter()
        done = min(episodes_done(trial_dir / f"seed_{s}") for s in args.seeds)
        for end in chunk_ends(run.episodes, self.every, done):
            rows = self._train(trial, dataclasses.replace(run, episodes=end), trial_dir)
            value = self._score(trial, rows)
            trial.report(value, end)
            if end < run.episodes and trial.should_prune():
                self._write(trial_dir, run, params, rows, value, pruned_at=end)
                self._say(trial, params, f"pruned after {end} episodes at ratio {value:.3f}", t0)
                raise optuna.TrialPruned(f"ratio {value:.3f} after {end} episodes")
        self._write(trial_dir, run, params, rows, value)
        self._say(
            trial,
            params,
            f"ratio {value:.3f} (successes {trial.user_attrs['mean_successes']:g}, "
            f"violations {trial.user_attrs['mean_violations']:g})",
            t0,
        )
        return value

    def _train(self, trial, run: RunConfig, trial_dir: Path) -> list[dict[str, Any]]:
        """The trial's seeds trained on to ``run.episodes`` (from their checkpoints), in the pool."""
        futures = [
            self.pool.submit(
                run_job,
                Job("train", trial_dir.name, self.args.method, s, run, str(trial_dir), str(self.out / "offline")),
            )
            for s in self.args.seeds
        ]
        try:
            return [f.result()["result"] for f in futures]
        except (Interrupted, KeyboardInterrupt) as exc:  # Ctrl-C (in the workers, or in this thread when it
            # runs the trial): the seeds keep their checkpoints; a rerun resumes this trial from them
            trial.set_user_attr("interrupted", True)
            self.interrupted.add(trial.number)
            interrupt_children()  # a SIGINT to this command alone: its workers stop at their checkpoints too
            if isinstance(exc, Interrupted):  # (an Exception: optimize's catch would go on to the next trial)
                raise KeyboardInterrupt(str(exc)) from exc
            raise

    @staticmethod
    def _score(trial, rows: list[dict[str, Any]]) -> float:
        successes = sum(r["successes"] for r in rows) / len(rows)
        violations = sum(r["violations"] for r in rows) / len(rows)
        trial.set_user_attr("mean_successes", successes)
        trial.set_user_attr("mean_violations", violations)
        return ratio(successes, violations)

    @staticmethod
    def _write(trial_dir: Path, run: RunConfig, params, rows, value: float, pruned_at: int | None = None) -> None:
        atomic.write_json(
            trial_dir / "summary.json",
            {
                "task": run.task,
                "method": run.method,
                "episodes": run.episodes,
                "params": params,
                "runs": rows,
                "mean_successes": sum(r["successes"] for r in rows) / len(rows),
                "mean_violations": sum(r["violations"] for r in rows) / len(rows),
                "ratio": value,
                **({"pruned_at": pruned_at} if pruned_at is not None else {}),
            },
        )

    def _say(self, trial, params: dict[str, float], what: str, t0: float) -> None:
        with self.lock:
            print(
                f"trial {trial.number}: "
                + ", ".join(f"{k.split('.')[1]}={v:g}" for k, v in params.items())
                + f" -> {what} in {time.perf_counter() - t0:.1f} s",
                flush=True,
            )


def main(argv: Sequence[str] | None = None) -> int:
    args = parser().parse_args(strip_ros_args(sys.argv[1:] if argv is None else argv))
    worker_sigint.command_takes_ctrl_c()
    try:
        if args.task not in SPACES:
            raise ConfigError(f"unknown task {args.task!r} (known: {', '.join(TASK_ENV_CONFIGS)})")
        for flag, value in (
            ("--trials", args.trials),
            ("--episodes", args.episodes),
            ("--workers", args.workers),
            ("--report-every", args.report_every),
            ("--startup-trials", args.startup_trials + 1),
        ):
            if value is not None and value < 1:
                raise ConfigError(f"{flag} must be >= 1, got {value}")
        check_seeds(args.seeds)
        if any(override_key(o) == "episodes" for o in args.overrides):
            raise ConfigError("--set episodes: a trial trains --episodes episodes; give that instead")
        space = SPACES[args.task]
        for corner in ({k: lo for k, (lo, hi, st) in space.items()}, {k: hi for k, (lo, hi, st) in space.items()}):
            check_files(
                trial_config(args.task, args.method, args.overrides, args.episodes, corner)
            )  # the whole box is valid
        optuna = require("optuna", "bresa tune")
        require("sqlalchemy", "bresa tune", "SQLAlchemy")  # (its RDB storage, tune.db)
    except ConfigError as exc:
        print(f"bresa tune: error: {exc}", file=sys.stderr)
        return 2
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    out: Path = args.out
    setup = {
        "task": args.task,
        "method": args.method,
        "seeds": args.seeds,
        "episodes": args.episodes,
        "overrides": args.overrides,
        "space": {k: list(v) for k, v in space.items()},
    }
    name = f"bresa_{args.task}_{args.method}"
    try:
        study = open_study(out, name, args.sampler_seed)
        saved = study.user_attrs.get("setup")
        if saved is not None and saved != json.loads(json.dumps(setup)):
            raise ConfigError(f"{out}/tune.db holds a tuning run with another setup ({saved}); choose another --out")
    except ConfigError as exc:
        print(f"bresa tune: error: {exc}", file=sys.stderr)
        return 2
    study.set_user_attr("setup", setup)
    # a rerun's sampler draws anew (with the same seed, TPE's start-up draws repeated the trials already run)
    study.sampler = optuna.samplers.TPESampler(seed=args.sampler_seed + len(study.get_trials(deepcopy=False)))
    if study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.RUNNING,)):
        print(
            f"bresa tune: waiting up to {GRACE_S + HEARTBEAT_S:g} s for the heartbeats of the trials left "
            "running to go stale",
            file=sys.stderr,
        )
        if still := fail_stale(study, GRACE_S + HEARTBEAT_S):
            print(f"bresa tune: {still} trials are still running in another process", file=sys.stderr)
    resume_interrupted(study, space)
    ended = (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED)
    finished = len(study.get_trials(deepcopy=False, states=ended))
    workers = args.workers or os.cpu_count() or 1
    pool = ProcessPoolExecutor(
        max_workers=workers, mp_context=worker_sigint.spawn_context(), initializer=worker_sigint.install
    )
    if args.pruner == "median":
        study.pruner = optuna.pruners.MedianPruner(n_startup_trials=args.startup_trials)
    else:
        study.pruner = optuna.pruners.NopPruner()
    objective = Objective(args, space, out, pool)
    quiet = QuietInterrupts(objective.interrupted)
    logging.getLogger(QuietInterrupts.LOGGER).addFilter(quiet)
    started = time.perf_counter()
    remaining = max(0, args.trials - finished)
    try:
        if remaining:
            study.optimize(objective, n_trials=remaining, n_jobs=max(1, workers // len(args.seeds)), catch=(Exception,))
    except KeyboardInterrupt:
        print(
            "bresa tune: interrupted; the same command resumes it (the running trials from their seeds' checkpoints)",
            file=sys.stderr,
        )
        return 130
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
        logging.getLogger(QuietInterrupts.LOGGER).removeFilter(quiet)
    complete = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
    failed = len(study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.FAIL,)))
    pruned = len(study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.PRUNED,)))
    if not complete:
        print(f"bresa tune: no trial finished ({failed} failed)", file=sys.stderr)
        return 1
    path = write_best(
        out,
        args.task,
        args.method,
        study.best_trial,
        {"finished": len(complete), "seeds": args.seeds, "episodes": args.episodes, "overrides": args.overrides},
    )
    best = study.best_trial
    print(
        f"{len(complete)} trials finished, {pruned} pruned ({remaining} run now, {failed} failed in all) in "
        f"{time.perf_counter() - started:.1f} s; best: trial {best.number}, ratio {best.value:.3f}, "
        + ", ".join(f"{k}={v:g}" for k, v in best.params.items())
        + f" -> {path}"
    )
    print(f"train with it as scored: {train_command(args.task, args.method, path, args.overrides, list(best.params))}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
