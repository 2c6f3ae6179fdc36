"""``bresa study CONFIG --out DIR``: one experiment of the paper's evaluation, every job of it, resumable.

CONFIG is a study file (a path, or a shipped name such as ``nav_main``, see ``config/studies``). Each
(setting, method, seed) is one independent job that writes ``DIR/<setting>/<method>/seed_<k>/``; each
(setting, method) gets the ``config.yaml`` and ``summary.json`` of a ``bresa train`` run, so
``bresa compare``, ``bresa evaluate`` and ``bresa report`` read them. Jobs run on a spawn process pool
(``--workers``) or as Ray tasks (``--ray``); finished jobs are skipped on a rerun, a job that raises is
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
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
import traceback
from collections import deque
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any, Sequence

import yaml

from bresa_agent import atomic, worker_sigint
from bresa_agent.cli import strip_ros_args
from bresa_agent.config import METHODS, ConfigError, load_saved_run
from bresa_agent.experiments.results_export import (
    code_version,
    commit_results,
    export_study,
    finished_rows,
    git_toplevel,
    import_finished,
    regenerate_readme,
)
from bresa_agent.experiments.study_config import PerturbationTest, Study, load_study
from bresa_agent.out_dir import begin_run_dir, check_layout, check_out_dir, config_differences, keep_saved
from bresa_agent.overrides import sets_key
from bresa_agent.training.jobs import INTERRUPT_AGAIN_S, CtrlC, Interrupted, Job, PoolBackend, RayBackend, Reinterrupt
from bresa_agent.training.run_records import TIMING_KEYS, best_of, best_seed, read_record


class WorkerLost(Exception):
    """A job whose pool worker process died under it (killed, out of memory)."""


MAX_ATTEMPTS = 2
"""A job that raises is retried once."""
INVOCATION_KEYS = ("started", "backend", "workers", "wall_s", "ran", "skipped", "failed", "interrupted", "code")
"""What ``study.json`` keeps of each run of the command (``invocations``; ``code``: the git commit and
``describe --dirty`` of the code that ran, the host and its CPU)."""
LEVEL_KEYS = ("runs", "successes", "violations", "reflexes", "ratio", "success_rate", "errors")
"""What ``perturbation.json`` keeps of each level's model test."""
EPISODES_POLL_S = 5.0
"""How often the progress display counts the episodes of the running training jobs."""


def episodes_written(job: Job) -> int:
    """Episodes a training job has written so far (rows of its ``episodes.csv``; 0 before the first, or
    where the file is on another machine's disk, as with Ray on a cluster without a shared directory)."""
    try:
        with open(Path(job.group_dir) / f"seed_{job.seed}" / "episodes.csv", "rb") as f:
            return max(f.read().count(b"\n") - 1, 0)
    except OSError:
        return 0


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
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override one config value in every job, after the study's own (repeatable)",
    )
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


class _Group:
    """One (setting, method): its finished rows and failures, written as a `bresa train` summary.json."""

    def __init__(self, study: Study, setting, method: str, out: Path):
        self.study, self.setting, self.method = study, setting, method
        self.run = study.runs[(setting.name, method)]
        self.dir = out / setting.name / method
        self.rows: dict[int, dict[str, Any]] = {}
        self.failed: dict[int, str] = {}
        self.pending: set[int] = set()
        """Seeds to train in this run."""
        self.deferred: set[int] = set()
        """Seeds left for a later run (``--seeds``): the model test waits for them."""
        self.taken: dict[int, dict[str, Any]] = {}
        """Seeds copied in from ``--results`` (their rows there)."""
        self.retrained: set[int] = set()
        """Seeds trained again in this run for their checkpoint (the model test's best seed)."""
        self.counted = 0
        """Tests of this group still to come that the progress bar's total counts."""
        self.source: Path | None = None
        """The ``--results`` folder of this (setting, method), where seeds were taken from it."""
        path = self.dir / "summary.json"
        if path.is_file():
            summary = read_record(path, json.loads)
            runs = summary.get("runs") if isinstance(summary, dict) else None
            if not isinstance(runs, list) or not all(isinstance(r, dict) for r in runs):
                raise ConfigError(f"{path} is not a run summary (no list of runs); move it away to rerun its jobs")
            for row in runs:
                if (
                    row.get("seed") in study.seeds
                    and row.get("episodes") == self.run.episodes
                    and (self.dir / f"seed_{row['seed']}" / "episodes.csv").is_file()
                ):
                    self.rows[row["seed"]] = row

    def check_config(self) -> None:
        saved = self.dir / "config.yaml"
        if saved.is_file():
            previous, sets = load_saved_run(saved), self.study.overrides(self.setting)
            self.run = keep_saved(previous, self.run, lambda key: any(sets_key(o, key) for o in sets))
            if differ := config_differences(previous, self.run):
                raise ConfigError(
                    f"{self.dir} holds a run with another config than setting {self.setting.name!r} "
                    f"of this study (in {', '.join(differ)}); choose another --out, or --set them "
                    "as the run has them"
                )
        check_layout(self.run, self.dir, "the jobs", "choose another --out")

    def write(self) -> None:
        runs = [self.rows[s] for s in self.study.seeds if s in self.rows]
        summary: dict[str, Any] = {
            "task": self.run.task,
            "method": self.method,
            "episodes": self.run.episodes,
            "study": self.study.name,
            "setting": self.setting.name,
            "value": self.setting.value,
            "overrides": self.study.overrides(self.setting),
            "runs": runs,
            "mean_successes": _mean(r["successes"] for r in runs),
            "mean_violations": _mean(r["violations"] for r in runs),
        }
        if self.failed:
            summary["failed"] = {str(s): why for s, why in sorted(self.failed.items())}
        atomic.write_json(self.dir / "summary.json", summary)

    def check_results(self, src: Path) -> None:
        """ConfigError where the results folder ``src`` of this (setting, method) holds another config or
        layout; a fresh study directory takes the results' ``KEPT_ON_RESUME`` values, so that a seed trained
        again for its checkpoint is trained as its results were."""
        if not (src / "config.yaml").is_file():
            return
        previous, sets = load_saved_run(src / "config.yaml"), self.study.overrides(self.setting)
        kept = keep_saved(previous, self.run, lambda key: any(sets_key(o, key) for o in sets))
        if differ := config_differences(previous, kept):
            raise ConfigError(
                f"--results {src} holds a run with another config than setting {self.setting.name!r} "
                f"of this study (in {', '.join(differ)}); choose another --results"
            )
        if not (self.dir / "config.yaml").is_file():
            self.run = kept
        check_layout(self.run, src, "the results", "choose another --results")

    def test_done(self, job: Job) -> bool:
        """Whether the group's model test ``job`` (in its env: ``job.env_overrides``) is done, of the best seed."""
        from bresa_agent.training.evaluate import default_out

        path = self.dir / default_out(None, job.env_overrides)
        if not path.is_file() or not self.rows:
            return False
        try:
            done = json.loads(path.read_text())
        except (OSError, UnicodeDecodeError, ValueError):
            return False  # a damaged result: the test runs again (resuming its episodes.csv) and rewrites it
        return (
            isinstance(done, dict)
            and done.get("runs") == job.episodes
            and done.get("test_seed") == job.test_seed
            and done.get("seed") == best_of(self.rows.values())
            and done.get("env", []) == list(job.env_overrides)
        )

    def write_perturbation(self, pt: PerturbationTest, levels: Sequence[Job]) -> None:
        """``perturbation.json``: the levels done of the perturbation test (``levels``: its jobs, by force)."""
        from bresa_agent.training.evaluate import default_out

        done = []
        for force, job in zip(pt.forces, levels):
            if self.test_done(job):
                result = json.loads((self.dir / default_out(None, job.env_overrides)).read_text())
                done.append({"push_force": force, **{k: result[k] for k in LEVEL_KEYS if k in result}})
        atomic.write_json(
            self.dir / "perturbation.json",
            {
                "task": self.run.task,
                "method": self.method,
                "seed": best_of(self.rows.values()),
                "test_seed": levels[0].test_seed,
                "runs": pt.episodes,
                "forces": list(pt.forces),
                "push_rate": self.run.env.push_rate,
                "push_duration": self.run.env.push_duration,
                "levels": done,
            },
        )

    def compare_retrained(self, seed: int, row: dict[str, Any]) -> str:
        """One line: the seed trained again for its checkpoint against its row in the results."""
        was = self.taken[seed]
        now, before = (row["successes"], row["violations"]), (was["successes"], was["violations"])
        head = f"{self.setting.name}/{self.method} seed {seed} trained again: {now[0]} successes, {now[1]} violations"
        episodes = [d / f"seed_{seed}" / "episodes.csv" for d in (self.dir, self.source)]
        if all(p.is_file() for p in episodes) and episodes[0].read_bytes() == episodes[1].read_bytes():
            return f"{head}, every episode as in the results"
        if now == before:
            return f"{head}, as in the results (some episodes differ)"
        return f"{head}; the results had {before[0]} and {before[1]}: this run's row replaces theirs"


def _mean(values) -> float:
    values = list(values)
    return round(sum(values) / len(values), 4) if values else 0.0


def _one_line(exc: BaseException) -> str:
    return "".join(traceback.format_exception_only(type(exc), exc)).strip().splitlines()[-1]


def bar_counts(counts: dict[str, int], running: int, records: dict) -> dict[str, int]:
    """The progress bar's postfix: jobs done, running, failed, retried and skipped (its n counts the ended)."""
    return dict(
        done=counts["done"],
        running=running,
        failed=counts["failed"],
        retried=counts["retried"],
        skipped=len(records) - counts["done"] - counts["failed"] - counts["interrupted"],
    )


def _chosen(flag: str, given: Sequence | None, allowed: Sequence) -> set:
    """What ``--<flag>`` chose: ``given`` (each once, and of ``allowed``, else ConfigError) or, when None, all."""
    if given is not None and (not given or not set(given) <= set(allowed) or len(set(given)) != len(given)):
        raise ConfigError(f"--{flag} {list(given)}: each once, and of the study's {flag} {list(allowed)}")
    return set(allowed if given is None else given)


class _Results:
    """``--results DIR [--commit]``: every finished job's results exported into DIR (``results_export``),
    with ``commit`` each export committed (that folder alone); a study resumed on a fresh ``--out`` (another
    machine, a fresh clone) counts the seeds of DIR as finished and copies them in, rather than training
    them again. A model test needs its best seed's checkpoint, which DIR does not hold: where the study
    directory lacks it, the study says so and trains that seed again first (seeded: its episodes are
    those of the results; on another machine's floating point they may differ, and the retrained seed's
    row replaces the results' one)."""

    def __init__(self, study: Study, folder: Path, commit: bool, out: Path):
        self.study, self.folder, self.commit, self.out = study, Path(folder), commit, Path(out)
        self.code = code_version()
        self.name = str(self.folder)
        """How commit messages name the folder: its path in its git work tree (results/maze_main)."""

    def check(self, groups: dict[tuple[str, str], _Group]) -> None:
        """ConfigError before anything is written: DIR is the study directory, unwritable, another study's,
        of another config, or (``commit``) not in a git work tree."""
        if self.folder.absolute() == self.out.absolute():
            raise ConfigError(f"--results {self.folder} is the --out directory; the results are a folder of their own")
        check_out_dir(self.folder, "--results")
        if self.commit:
            top = git_toplevel(self.folder)
            self.name = os.path.relpath(self.folder.absolute(), top)
        if (self.folder / "study.yaml").is_file():
            theirs = (read_record(self.folder / "study.yaml", yaml.safe_load) or {}).get("study")
            if theirs != self.study.name:
                raise ConfigError(f"--results {self.folder} holds study {theirs!r}, not {self.study.name!r}")
        for g in groups.values():
            g.check_results(self.folder / g.setting.name / g.method)

    def take(self, groups: dict[tuple[str, str], _Group], before: dict[str, Any]) -> dict[str, Any]:
        """Copy the finished seeds of DIR that the study directory lacks (and has no checkpoint of: that seed
        resumes from it) into it; returns the study record to resume (DIR's where ``--out`` has none)."""
        for g in groups.values():
            src = self.folder / g.setting.name / g.method
            rows = {
                s: r
                for s, r in finished_rows(src).items()
                if s in self.study.seeds
                and r.get("episodes") == g.run.episodes
                and s not in g.rows
                and not (g.dir / f"seed_{s}" / "checkpoint.pt").is_file()
            }
            import_finished(src, g.dir, sorted(rows))
            g.rows.update(rows)
            g.source = src
            g.taken.update(rows)
        if not before and (self.folder / "study.json").is_file():  # its earlier runs' records and wall times
            before = read_record(self.folder / "study.json", json.loads)
        return before if isinstance(before, dict) and isinstance(before.get("jobs", []), list) else {}

    def keep(self, what: str, say) -> None:
        """Export the study directory into DIR (and commit it, ``what`` naming the job); a failure is said in
        one line and the study goes on (the next job's export tries again)."""
        try:
            export_study(self.out, self.folder, self.code)
            if self.commit:
                readme, why = regenerate_readme(self.folder)
                if why:
                    say(why)
                commit_results(self.folder, f"{self.name}: {what}", also=[readme] if readme else [])
        except (ValueError, OSError, RuntimeError, subprocess.SubprocessError) as exc:  # (ConfigError: a ValueError)
            say(f"results of {what} not {'committed' if self.commit else 'exported'} to {self.folder}: {exc}")


def _check_out(study: Study, out: Path) -> None:
    """ConfigError where ``out`` is a file, not writable, or another study's directory."""
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {out} is a file, not a study directory")
    check_out_dir(out)
    if (out / "study.yaml").is_file():  # another study's directory: its report would mix the two
        try:
            theirs = (yaml.safe_load((out / "study.yaml").read_text()) or {}).get("study")
        except (yaml.YAMLError, AttributeError):
            theirs = "(unreadable)"
        if theirs != study.name:
            raise ConfigError(f"{out} holds study {theirs!r}, not {study.name!r}; choose another --out")


def _read_before(out: Path) -> dict[str, Any]:
    """The study record of the earlier runs of the command in ``out`` ({} for none), or ConfigError."""
    before = read_record(out / "study.json", json.loads) if (out / "study.json").is_file() else {}
    if not isinstance(before, dict) or not isinstance(before.get("jobs", []), list):
        raise ConfigError(f"{out / 'study.json'} is not a study record; move it away (or choose another --out)")
    return before


class _Runner:
    """One run of ``bresa study``: its jobs planned, run on a backend, recorded."""

    def __init__(
        self,
        study: Study,
        out: Path,
        groups: dict[tuple[str, str], _Group],
        backend,
        before: dict[str, Any],
        chosen: tuple[set, set, set],
        results: _Results | None,
    ):
        self.study, self.out, self.groups, self.backend, self.before = study, out, groups, backend, before
        self.chosen, self.chosen_settings, self.chosen_methods = chosen
        self.results = results
        self.earlier = {j.get("job"): j for j in before.get("jobs", []) if isinstance(j, dict)}
        self.records: dict[str, dict[str, Any]] = {}
        self.queue: deque[Job] = deque()
        self.attempts: dict[str, int] = {}
        self.inflight: dict[Any, tuple[Job, float]] = {}
        self.counts = {"done": 0, "failed": 0, "retried": 0, "interrupted": 0, "not_started": 0}
        self.ctrl_c, self.reinterrupt, self.said = CtrlC(), Reinterrupt(), False
        self.bar = None
        self.last_shown: tuple[dict[str, Any], int] | None = None
        self.episodes, self.counted_jobs, self.episodes_counted = "", [], -EPISODES_POLL_S
        mt = study.model_test
        self.tests = [
            g
            for g in groups.values()  # of the chosen settings and methods: the others wait, as training
            if mt
            and g.method in mt.methods
            and g.setting.name in self.chosen_settings
            and g.method in self.chosen_methods
        ]

    def skipped(self, key: str, **now: Any) -> dict[str, Any]:
        """A job finished before: its earlier record (host, timings), marked skipped for this run."""
        kept = {k: v for k, v in self.earlier.get(key, {}).items() if k not in ("status", "attempts")}
        return {**kept, "job": key, "status": "skipped", "attempts": 0, **now}

    def train_job(self, g: _Group, seed: int) -> Job:
        return Job("train", g.setting.name, g.method, seed, g.run, str(g.dir), str(self.out / "offline"))

    def test_jobs(self, g: _Group) -> list[Job]:
        """The group's model test and, with ``perturbation_test``, its levels (the same test, pushed)."""
        mt, pt = self.study.model_test, self.study.perturbation_test
        jobs = [
            Job(
                "evaluate",
                g.setting.name,
                g.method,
                -1,
                g.run,
                str(g.dir),
                episodes=mt.episodes,
                test_seed=mt.test_seed,
            )
        ]
        return jobs + [
            Job(
                "evaluate",
                g.setting.name,
                g.method,
                -1,
                g.run,
                str(g.dir),
                episodes=pt.episodes,
                test_seed=mt.test_seed,
                env_overrides=pt.overrides(f),
            )
            for f in (pt.forces if pt else ())
        ]

    def plan(self) -> None:
        """Queue the unfinished training jobs, seed-major (a study stopped part-way has like-for-like seeds of
        every group); count the tests to come."""
        for seed in self.study.seeds:
            for g in self.groups.values():
                job = self.train_job(g, seed)
                if seed in g.rows:
                    self.records[job.key] = self.skipped(
                        job.key, wall_s=g.rows[seed].get("wall_s"), job_wall_s=g.rows[seed].get("job_wall_s")
                    )
                elif (
                    seed not in self.chosen
                    or g.setting.name not in self.chosen_settings
                    or g.method not in self.chosen_methods
                ):
                    g.deferred.add(seed)
                else:
                    g.pending.add(seed)
                    self.queue.append(job)
        for g in self.tests:
            if g.deferred:
                continue  # its tests wait for every seed
            g.counted = len(self.test_jobs(g)) if g.pending or not g.rows else len(self.todo_tests(g))

    def todo_tests(self, g: _Group) -> list[Job]:
        """The group's tests not done (those done are recorded as skipped)."""
        todo = []
        for job in self.test_jobs(g):
            if g.test_done(job):
                self.records[job.key] = self.skipped(job.key)
            else:
                todo.append(job)
        return todo

    def count(self, g: _Group, expected: int, added: int = 0) -> None:
        """The bar's total: ``added`` jobs queued now and ``expected`` tests to come instead of ``g.counted``."""
        if self.bar:
            self.bar.total += added + expected - g.counted
        g.counted = expected

    def start_tests(self, g: _Group) -> None:
        """The group's training is complete: queue its tests not done, or first train its best seed again
        where its checkpoint is not in the study directory (a seed taken from ``--results``)."""
        todo = self.todo_tests(g)
        seed = best_seed(g.dir) if todo else None
        if seed is not None and not (g.dir / f"seed_{seed}" / "checkpoint.pt").is_file() and seed not in g.retrained:
            self.say(
                f"the model test of {g.setting.name}/{g.method} needs its best seed {seed}'s checkpoint, which "
                f"{g.dir} does not hold (its results came from --results): training seed {seed} again "
                "(seeded as before) first"
            )
            g.retrained.add(seed)
            g.rows.pop(seed)
            g.write()
            g.pending.add(seed)
            self.records.pop(self.train_job(g, seed).key, None)
            self.queue.append(self.train_job(g, seed))
            self.count(g, len(todo), added=1)
            return
        self.queue.extend(todo)
        self.count(g, 0, added=len(todo))

    def say(self, msg: str) -> None:
        """To stderr, where the bar is (tqdm.write's default is stdout), above the bar when there is one."""
        if self.bar:
            self.bar.write(msg, file=sys.stderr)
        else:
            print(msg, file=sys.stderr)

    def run(self, show_progress: bool) -> None:
        wait = True  # for the running jobs, at the end
        try:
            self.ctrl_c.install()
            atomic.write_text(self.out / "study.yaml", yaml.safe_dump(self.study.to_dict(), sort_keys=False))
            for g in self.groups.values():
                begin_run_dir(g.run, g.dir)
                g.write()
            if show_progress:
                from tqdm import tqdm

                self.bar = tqdm(
                    total=len(self.queue) + sum(g.counted for g in self.tests),
                    desc=f"study {self.study.name}",
                    unit="job",
                    dynamic_ncols=True,
                )
            for g in self.tests:  # groups whose training was complete already
                if not g.pending and not g.deferred and g.rows:
                    self.start_tests(g)
            self.loop()
            if self.bar:
                self.bar.set_postfix(bar_counts(self.counts, 0, self.records), refresh=True)
                self.bar.close()
        except KeyboardInterrupt:  # the second Ctrl-C: stop the running jobs now
            wait = False
            raise
        finally:
            try:
                self.backend.close(wait=wait)
            finally:
                self.ctrl_c.restore()

    def loop(self) -> None:
        while self.queue or self.inflight:
            if self.ctrl_c.at is not None:  # Ctrl-C: no job starts any more (a retry neither)
                self.wind_down()
            while self.queue and len(self.inflight) < self.backend.workers:
                job = self.queue.popleft()
                self.attempts[job.key] = self.attempts.get(job.key, 0) + 1
                self.inflight[self.backend.submit(job)] = (job, time.perf_counter())
            if self.bar:
                self.show()
            for handle in self.backend.wait(list(self.inflight), timeout=0.5):
                self.finished(handle)

    def wind_down(self) -> None:
        if not self.said:
            self.say(
                f"interrupt: stopping {len(self.inflight)} running jobs at their last checkpoint, "
                f"{len(self.queue)} not started (Ctrl-C again to stop waiting)"
            )
            self.said = True
        self.counts["not_started"] += len(self.queue)
        if self.bar:
            self.bar.total -= len(self.queue)
        self.queue.clear()
        if self.inflight and self.reinterrupt.due(self.ctrl_c.at):
            if self.reinterrupt.times > 1:
                self.say(
                    f"{len(self.inflight)} jobs still running {INTERRUPT_AGAIN_S:.0f} s after their interrupt: "
                    "interrupting them again"
                )
            self.backend.interrupt(list(self.inflight))

    def show(self) -> None:
        """A log file gets a line when the counts change; a terminal also sees the clock run."""
        running = [job for job, _ in self.inflight.values() if job.kind == "train"]
        if running != self.counted_jobs or time.perf_counter() - self.episodes_counted >= EPISODES_POLL_S:
            self.episodes = (
                (
                    f"{sum(episodes_written(job) for job in running)}/"  # of the running jobs
                    f"{sum(job.run.episodes for job in running)}"
                )
                if running
                else ""
            )
            self.counted_jobs, self.episodes_counted = running, time.perf_counter()
        shown = bar_counts(self.counts, len(self.inflight), self.records)
        if self.episodes:
            shown["episodes"] = self.episodes
        if (shown, self.bar.n) != self.last_shown:  # bar.n: update() alone may not print (tqdm's mininterval)
            self.bar.set_postfix(shown, refresh=True)
            self.last_shown = (shown, self.bar.n)
        elif sys.stderr.isatty():
            self.bar.refresh()

    def finished(self, handle) -> None:
        """A job ended: record it (a failure retried once), export it, and start the tests it completes."""
        job, t0 = self.inflight.pop(handle)
        g = self.groups[(job.setting, job.method)]
        failure: Exception | None = None
        try:
            res = self.backend.result(handle)
        except Interrupted:
            self.stopped(job, t0)
            return
        except BrokenProcessPool as exc:
            if self.ctrl_c.at is not None:  # a worker that Ctrl-C stopped between two jobs
                self.stopped(job, None)
                return
            # a worker died (killed, out of memory): every job in the pool ends so, and which one took the
            # worker down is not known; each counts it as a failed attempt (a fresh pool retries)
            failure = WorkerLost(f"its worker process died ({exc})")
        except Exception as exc:  # one job failing does not stop the others
            failure = exc
        if failure is not None:
            if not self.failed(job, g, failure, t0):
                return  # retried
        else:
            self.done(job, g, res)
        if self.bar:  # the counts first: update() draws the bar
            shown = {
                **bar_counts(self.counts, len(self.inflight), self.records),
                **({"episodes": self.episodes} if self.episodes else {}),
            }
            self.bar.set_postfix(shown, refresh=False)
            self.bar.update(1)
            self.last_shown = (shown, self.bar.n)
        if job.kind == "train" and not g.pending and not g.deferred and g in self.tests and self.ctrl_c.at is None:
            if not g.rows:
                self.say(f"no model test of {g.setting.name}/{g.method}: no seed finished")
                self.count(g, 0)
            else:
                self.start_tests(g)

    def stopped(self, job: Job, t0: float | None) -> None:
        self.counts["interrupted"] += 1
        self.records[job.key] = {
            "job": job.key,
            "status": "interrupted",
            "attempts": self.attempts[job.key],
            **({"job_wall_s": round(time.perf_counter() - t0, 2)} if t0 is not None else {}),
        }

    def failed(self, job: Job, g: _Group, failure: Exception, t0: float) -> bool:
        """A job that raised: retried (False) or, on its last attempt, recorded as failed (True)."""
        why = _one_line(failure)
        if self.attempts[job.key] < MAX_ATTEMPTS:
            self.counts["retried"] += 1
            self.say(f"job {job.key} failed (attempt {self.attempts[job.key]} of {MAX_ATTEMPTS}), retrying: {why}")
            self.queue.append(job)
            return False
        detail = (
            ""
            if isinstance(failure, atomic.WriteFailed)
            else "\n" + "".join(traceback.format_exception(failure)).rstrip()
        )  # a full disk: its one line says it all
        self.say(f"job {job.key} failed {MAX_ATTEMPTS} times: {why}{detail}")
        self.counts["failed"] += 1
        self.records[job.key] = {
            "job": job.key,
            "status": "failed",
            "attempts": self.attempts[job.key],
            "error": why,
            "job_wall_s": round(time.perf_counter() - t0, 2),
        }
        if job.kind == "train":
            g.failed[job.seed] = why
            g.pending.discard(job.seed)
            g.write()
        return True

    def done(self, job: Job, g: _Group, res: dict[str, Any]) -> None:
        self.counts["done"] += 1
        self.records[job.key] = {
            "job": job.key,
            "status": "done",
            "attempts": self.attempts[job.key],
            "wall_s": res["result"].get("wall_s"),
            "job_wall_s": res["job_wall_s"],
            "host": res["host"],
            **{k: res["result"][k] for k in TIMING_KEYS if k in res["result"]},
        }
        if job.kind == "train":
            if job.seed in g.retrained and job.seed in g.taken:
                self.say(g.compare_retrained(job.seed, res["result"]))
            g.rows[job.seed] = {**res["result"], "job_wall_s": res["job_wall_s"]}
            g.failed.pop(job.seed, None)
            g.pending.discard(job.seed)
            g.write()
            what = f"{g.setting.name}/{g.method} seed {job.seed}"
        else:
            from bresa_agent.training.evaluate import default_out

            atomic.write_json(g.dir / default_out(None, job.env_overrides), res["result"])
            what = f"{g.setting.name}/{g.method} model test"
            if job.env_overrides:
                g.write_perturbation(self.study.perturbation_test, self.test_jobs(g)[1:])
                what = f"{g.setting.name}/{g.method} perturbation test, {', '.join(job.env_overrides)}"
        if self.results:
            self.results.keep(what, self.say)

    def record(self, started: float, t_started: float, code: dict[str, Any]) -> dict[str, Any]:
        """The study record (``out/study.json``): this run's counts, every run of the command so far (a resumed
        study's wall time is their sum) and each job's record."""
        jobs = sorted(self.records.values(), key=lambda r: r["job"])
        record = {
            "study": self.study.name,
            "task": self.study.task,
            "out": str(self.out),
            "backend": self.backend.name,
            "workers": self.backend.workers,
            "wall_s": round(time.perf_counter() - started, 2),
            "ran": sum(r["status"] != "skipped" for r in jobs),
            "skipped": sum(r["status"] == "skipped" for r in jobs),
            "failed": sum(r["status"] == "failed" for r in jobs),
            "retried": self.counts["retried"],
            "interrupted": self.ctrl_c.at is not None,
            "not_started": self.counts["not_started"],
            "deferred": sum(len(g.deferred) for g in self.groups.values()),
            "code": code,
        }
        before = self.before
        runs = before.get("invocations") or ([{k: before[k] for k in INVOCATION_KEYS if k in before}] if before else [])
        record["invocations"] = [
            *runs,
            {
                "started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(t_started)),
                **{k: record[k] for k in INVOCATION_KEYS if k != "started"},
            },
        ]
        record["wall_s_all"] = round(sum(r.get("wall_s") or 0.0 for r in record["invocations"]), 2)
        record["jobs"] = jobs
        return record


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
    ``out/study.json``). ``results``: export each finished job there, take its finished seeds (``_Results``);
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
    _check_out(study, out)
    groups = {(s.name, m): _Group(study, s, m, out) for s in study.settings for m in study.methods}
    for g in groups.values():
        g.check_config()
    if workers is not None and workers < 1:
        raise ConfigError(f"--workers must be >= 1, got {workers}")
    before = _read_before(out)
    keeper = _Results(study, results, commit, out) if results is not None else None
    if keeper:
        keeper.check(groups)
    backend = RayBackend(ray, workers) if ray else PoolBackend(workers or os.cpu_count() or 1)
    if keeper:
        before = keeper.take(groups, before)
    runner = _Runner(study, out, groups, backend, before, chosen, keeper)
    runner.plan()
    runner.run(show_progress)
    if plots:
        from bresa_agent.training.plots import plot_run

        for g in groups.values():
            if g.rows:
                plot_run(g.dir, g.run)
    record = runner.record(started, t_started, keeper.code if keeper else code_version())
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
