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
model tests) wait for a later run of the same command.
"""
from __future__ import annotations

import argparse
import json
import os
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
from bresa_agent.jobs import INTERRUPT_AGAIN_S, CtrlC, Interrupted, Job, PoolBackend, RayBackend, Reinterrupt
from bresa_agent.out_dir import begin_run_dir, check_layout, check_out_dir, config_differences, keep_saved
from bresa_agent.overrides import sets_key
from bresa_agent.results import TIMING_KEYS, read_record
from bresa_agent.studies import Study, load_study


class WorkerLost(Exception):
    """A job whose pool worker process died under it (killed, out of memory)."""


MAX_ATTEMPTS = 2
"""A job that raises is retried once."""
INVOCATION_KEYS = ("started", "backend", "workers", "wall_s", "ran", "skipped", "failed", "interrupted")
"""What ``study.json`` keeps of each run of the command (``invocations``)."""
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
    p.add_argument("--workers", type=int, default=None,
                   help="parallel jobs (default: one per core; with --ray: the cluster's CPUs)")
    p.add_argument("--ray", default=None, metavar="ADDRESS",
                   help="run the jobs as Ray tasks: local (start a Ray instance here), auto (this machine's "
                        "cluster), host:port or ray://host:port")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override one config value in every job, after the study's own (repeatable)")
    p.add_argument("--seeds", type=int, nargs="+", default=None, metavar="K",
                   help="train only these of the study's seeds now; the others wait for a later run, and so "
                        "does the model test (default: every seed)")
    p.add_argument("--settings", nargs="+", default=None, metavar="NAME",
                   help="train only these of the study's settings now (e.g. sigma_0.04); the others wait for a "
                        "later run (default: every setting)")
    p.add_argument("--methods", nargs="+", default=None, metavar="METHOD", choices=METHODS,
                   help="train only these of the study's methods now (bresa, baseline); the others wait for a "
                        "later run (default: every method)")
    p.add_argument("--plots", action="store_true", help="also write each run's learning curves, as bresa train does")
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
        path = self.dir / "summary.json"
        if path.is_file():
            summary = read_record(path, json.loads)
            runs = summary.get("runs") if isinstance(summary, dict) else None
            if not isinstance(runs, list) or not all(isinstance(r, dict) for r in runs):
                raise ConfigError(f"{path} is not a run summary (no list of runs); move it away to rerun its jobs")
            for row in runs:
                if row.get("seed") in study.seeds and row.get("episodes") == self.run.episodes and \
                        (self.dir / f"seed_{row['seed']}" / "episodes.csv").is_file():
                    self.rows[row["seed"]] = row

    def check_config(self) -> None:
        saved = self.dir / "config.yaml"
        if saved.is_file():
            previous, sets = load_saved_run(saved), self.study.overrides(self.setting)
            self.run = keep_saved(previous, self.run, lambda key: any(sets_key(o, key) for o in sets))
            if differ := config_differences(previous, self.run):
                raise ConfigError(f"{self.dir} holds a run with another config than setting {self.setting.name!r} "
                                  f"of this study (in {', '.join(differ)}); choose another --out, or --set them "
                                  "as the run has them")
        check_layout(self.run, self.dir, "the jobs", "choose another --out")

    def write(self) -> None:
        runs = [self.rows[s] for s in self.study.seeds if s in self.rows]
        summary: dict[str, Any] = {
            "task": self.run.task, "method": self.method, "episodes": self.run.episodes,
            "study": self.study.name, "setting": self.setting.name, "value": self.setting.value,
            "overrides": self.study.overrides(self.setting), "runs": runs,
            "mean_successes": _mean(r["successes"] for r in runs),
            "mean_violations": _mean(r["violations"] for r in runs)}
        if self.failed:
            summary["failed"] = {str(s): why for s, why in sorted(self.failed.items())}
        atomic.write_json(self.dir / "summary.json", summary)

    def model_test_done(self) -> bool:
        from bresa_agent.results import best_seed

        path, mt = self.dir / "evaluate.json", self.study.model_test
        if not path.is_file() or not self.rows:
            return False
        try:
            done = json.loads(path.read_text())
        except (OSError, UnicodeDecodeError, ValueError):
            return False  # a damaged result: the test runs again (resuming its episodes.csv) and rewrites it
        return isinstance(done, dict) and done.get("runs") == mt.episodes and \
            done.get("test_seed") == mt.test_seed and done.get("seed") == best_seed(self.dir)


def _mean(values) -> float:
    values = list(values)
    return round(sum(values) / len(values), 4) if values else 0.0


def _one_line(exc: BaseException) -> str:
    return "".join(traceback.format_exception_only(type(exc), exc)).strip().splitlines()[-1]


def bar_counts(counts: dict[str, int], running: int, records: dict) -> dict[str, int]:
    """The progress bar's postfix: jobs done, running, failed, retried and skipped (its n counts the ended)."""
    return dict(done=counts["done"], running=running, failed=counts["failed"], retried=counts["retried"],
                skipped=len(records) - counts["done"] - counts["failed"] - counts["interrupted"])


def _chosen(flag: str, given: Sequence | None, allowed: Sequence) -> set:
    """What ``--<flag>`` chose: ``given`` (each once, and of ``allowed``, else ConfigError) or, when None, all."""
    if given is not None and (not given or not set(given) <= set(allowed) or len(set(given)) != len(given)):
        raise ConfigError(f"--{flag} {list(given)}: each once, and of the study's {flag} {list(allowed)}")
    return set(allowed if given is None else given)


def run_study(study: Study, out: Path, workers: int | None = None, ray: str | None = None,
              show_progress: bool = True, plots: bool = False, seeds: Sequence[int] | None = None,
              settings: Sequence[str] | None = None, methods: Sequence[str] | None = None) -> dict[str, Any]:
    """Run every unfinished job of ``study`` into ``out`` (of ``seeds``, ``settings`` and ``methods`` only, when given:
    the other jobs and their model tests wait for a later run); returns the study record (also
    ``out/study.json``).
    Raises ConfigError before writing anything when the output holds other configs or Ray is unreachable."""
    started, t_started = time.perf_counter(), time.time()
    out = Path(out)
    chosen = _chosen("seeds", seeds, study.seeds)
    chosen_settings = _chosen("settings", settings, [s.name for s in study.settings])
    chosen_methods = _chosen("methods", methods, study.methods)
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
    groups = {(s.name, m): _Group(study, s, m, out) for s in study.settings for m in study.methods}
    for g in groups.values():
        g.check_config()
    if workers is not None and workers < 1:
        raise ConfigError(f"--workers must be >= 1, got {workers}")
    before = read_record(out / "study.json", json.loads) if (out / "study.json").is_file() else {}
    if not isinstance(before, dict) or not isinstance(before.get("jobs", []), list):
        raise ConfigError(f"{out / 'study.json'} is not a study record; move it away (or choose another --out)")
    backend = RayBackend(ray, workers) if ray else PoolBackend(workers or os.cpu_count() or 1)
    earlier = {j.get("job"): j for j in before.get("jobs", []) if isinstance(j, dict)}
    records: dict[str, dict[str, Any]] = {}

    def skipped(key: str, **now: Any) -> dict[str, Any]:
        """A job finished before: its earlier record (host, timings), marked skipped for this run."""
        kept = {k: v for k, v in earlier.get(key, {}).items() if k not in ("status", "attempts")}
        return {**kept, "job": key, "status": "skipped", "attempts": 0, **now}

    queue: deque[Job] = deque()
    for seed in study.seeds:  # seed-major: a study stopped part-way has like-for-like seeds of every group
        for g in groups.values():
            job = Job("train", g.setting.name, g.method, seed, g.run, str(g.dir), str(out / "offline"))
            if seed in g.rows:
                records[job.key] = skipped(job.key, wall_s=g.rows[seed].get("wall_s"),
                                           job_wall_s=g.rows[seed].get("job_wall_s"))
            elif seed not in chosen or g.setting.name not in chosen_settings or g.method not in chosen_methods:
                g.deferred.add(seed)
            else:
                g.pending.add(seed)
                queue.append(job)
    mt = study.model_test
    tests = [g for g in groups.values()  # of the chosen settings and methods: the others wait, as their training
             if mt and g.method in mt.methods and g.setting.name in chosen_settings and g.method in chosen_methods]

    def model_test(g: _Group) -> Job:
        return Job("evaluate", g.setting.name, g.method, -1, g.run, str(g.dir), episodes=mt.episodes,
                   test_seed=mt.test_seed)

    n_tests = 0
    for g in tests:
        if g.deferred:
            continue  # its model test waits for every seed
        if not g.pending and g.model_test_done():
            records[model_test(g).key] = skipped(model_test(g).key)
        else:
            n_tests += 1
    ctrl_c = CtrlC()
    wait = True  # for the running jobs, at the end
    try:
        ctrl_c.install()
        atomic.write_text(out / "study.yaml", yaml.safe_dump(study.to_dict(), sort_keys=False))
        for g in groups.values():
            begin_run_dir(g.run, g.dir)
            g.write()
        bar = None
        if show_progress:
            from tqdm import tqdm

            bar = tqdm(total=len(queue) + n_tests, desc=f"study {study.name}", unit="job", dynamic_ncols=True)

        def say(msg: str) -> None:
            """To stderr, where the bar is (tqdm.write's default is stdout), above the bar when there is one."""
            if bar:
                bar.write(msg, file=sys.stderr)
            else:
                print(msg, file=sys.stderr)

        for g in tests:  # groups whose training was complete already
            if not g.pending and not g.deferred and g.rows and model_test(g).key not in records:
                queue.append(model_test(g))
        attempts: dict[str, int] = {}
        inflight: dict[Any, tuple[Job, float]] = {}
        counts = {"done": 0, "failed": 0, "retried": 0, "interrupted": 0, "not_started": 0}
        said, reinterrupt = False, Reinterrupt()
        last_shown: tuple[dict[str, Any], int] | None = None
        live = bool(bar) and sys.stderr.isatty()
        episodes, counted_jobs, episodes_counted = "", [], -EPISODES_POLL_S
        while queue or inflight:
            if ctrl_c.at is not None:  # Ctrl-C: no job starts any more (a retry neither)
                if not said:
                    say(f"interrupt: stopping {len(inflight)} running jobs at their last checkpoint, "
                        f"{len(queue)} not started (Ctrl-C again to stop waiting)")
                    said = True
                counts["not_started"] += len(queue)
                if bar:
                    bar.total -= len(queue)
                queue.clear()
                if inflight and reinterrupt.due(ctrl_c.at):
                    if reinterrupt.times > 1:
                        say(f"{len(inflight)} jobs still running {INTERRUPT_AGAIN_S:.0f} s after their interrupt: "
                            "interrupting them again")
                    backend.interrupt(list(inflight))
            while queue and len(inflight) < backend.workers:
                job = queue.popleft()
                attempts[job.key] = attempts.get(job.key, 0) + 1
                inflight[backend.submit(job)] = (job, time.perf_counter())
            if bar:  # a log file gets a line when the counts change; a terminal also sees the clock run
                running = [job for job, _ in inflight.values() if job.kind == "train"]
                if running != counted_jobs or time.perf_counter() - episodes_counted >= EPISODES_POLL_S:
                    episodes = (f"{sum(episodes_written(job) for job in running)}/"  # of the running jobs
                                f"{sum(job.run.episodes for job in running)}") if running else ""
                    counted_jobs, episodes_counted = running, time.perf_counter()
                shown = bar_counts(counts, len(inflight), records)
                if episodes:
                    shown["episodes"] = episodes
                if (shown, bar.n) != last_shown:  # bar.n: update() alone may not print (tqdm's mininterval)
                    bar.set_postfix(shown, refresh=True)
                    last_shown = (shown, bar.n)
                elif live:
                    bar.refresh()
            for handle in backend.wait(list(inflight), timeout=0.5):
                job, t0 = inflight.pop(handle)
                g = groups[(job.setting, job.method)]
                failure: Exception | None = None
                try:
                    res = backend.result(handle)
                except Interrupted:
                    counts["interrupted"] += 1
                    records[job.key] = {"job": job.key, "status": "interrupted", "attempts": attempts[job.key],
                                        "job_wall_s": round(time.perf_counter() - t0, 2)}
                    continue
                except BrokenProcessPool as exc:
                    if ctrl_c.at is not None:  # a worker that Ctrl-C stopped between two jobs
                        counts["interrupted"] += 1
                        records[job.key] = {"job": job.key, "status": "interrupted", "attempts": attempts[job.key]}
                        continue
                    # a worker died (killed, out of memory): every job in the pool ends so, and which one took
                    # the worker down is not known; each counts it as a failed attempt (a fresh pool retries)
                    failure = WorkerLost(f"its worker process died ({exc})")
                except Exception as exc:  # one job failing does not stop the others
                    failure = exc
                if failure is not None:
                    why = _one_line(failure)
                    if attempts[job.key] < MAX_ATTEMPTS:
                        counts["retried"] += 1
                        say(f"job {job.key} failed (attempt {attempts[job.key]} of {MAX_ATTEMPTS}), retrying: {why}")
                        queue.append(job)
                        continue
                    say(f"job {job.key} failed {MAX_ATTEMPTS} times: {why}\n" +
                        "".join(traceback.format_exception(failure)).rstrip())
                    counts["failed"] += 1
                    records[job.key] = {"job": job.key, "status": "failed", "attempts": attempts[job.key],
                                        "error": why, "job_wall_s": round(time.perf_counter() - t0, 2)}
                    if job.kind == "train":
                        g.failed[job.seed] = why
                        g.pending.discard(job.seed)
                        g.write()
                else:
                    counts["done"] += 1
                    records[job.key] = {"job": job.key, "status": "done", "attempts": attempts[job.key],
                                        "wall_s": res["result"].get("wall_s"), "job_wall_s": res["job_wall_s"],
                                        "host": res["host"],
                                        **{k: res["result"][k] for k in TIMING_KEYS if k in res["result"]}}
                    if job.kind == "train":
                        g.rows[job.seed] = {**res["result"], "job_wall_s": res["job_wall_s"]}
                        g.failed.pop(job.seed, None)
                        g.pending.discard(job.seed)
                        g.write()
                    else:
                        atomic.write_json(g.dir / "evaluate.json", res["result"])
                if bar:  # the counts first: update() draws the bar
                    shown = {**bar_counts(counts, len(inflight), records),
                             **({"episodes": episodes} if episodes else {})}
                    bar.set_postfix(shown, refresh=False)
                    bar.update(1)
                    last_shown = (shown, bar.n)
                if job.kind == "train" and not g.pending and not g.deferred and g in tests and ctrl_c.at is None:
                    if not g.rows:
                        say(f"no model test of {g.setting.name}/{g.method}: no seed finished")
                        if bar:
                            bar.total -= 1
                    elif g.model_test_done():
                        records[model_test(g).key] = skipped(model_test(g).key)
                        if bar:
                            bar.total -= 1
                    else:
                        queue.append(model_test(g))
        if bar:
            bar.set_postfix(bar_counts(counts, 0, records), refresh=True)
            bar.close()
    except KeyboardInterrupt:  # the second Ctrl-C: stop the running jobs now
        wait = False
        raise
    finally:
        try:
            backend.close(wait=wait)
        finally:
            ctrl_c.restore()
    if plots:
        from bresa_agent.plots import plot_run

        for g in groups.values():
            if g.rows:
                plot_run(g.dir, g.run)
    jobs = sorted(records.values(), key=lambda r: r["job"])
    record = {"study": study.name, "task": study.task, "out": str(out), "backend": backend.name,
              "workers": backend.workers, "wall_s": round(time.perf_counter() - started, 2),
              "ran": sum(r["status"] != "skipped" for r in jobs), "skipped": sum(r["status"] == "skipped" for r in jobs),
              "failed": sum(r["status"] == "failed" for r in jobs), "retried": counts["retried"],
              "interrupted": ctrl_c.at is not None, "not_started": counts["not_started"],
              "deferred": sum(len(g.deferred) for g in groups.values())}
    # every run of the command so far (a resumed study's wall time is their sum), then this one's jobs
    runs = before.get("invocations") or ([{k: before[k] for k in INVOCATION_KEYS if k in before}] if before else [])
    record["invocations"] = [*runs, {"started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(t_started)),
                                     **{k: record[k] for k in INVOCATION_KEYS if k != "started"}}]
    record["wall_s_all"] = round(sum(r.get("wall_s") or 0.0 for r in record["invocations"]), 2)
    record["jobs"] = jobs
    atomic.write_json(out / "study.json", record)
    return record


def main(argv: Sequence[str] | None = None) -> int:
    args = parser().parse_args(strip_ros_args(sys.argv[1:] if argv is None else argv))
    worker_sigint.command_takes_ctrl_c()
    try:
        study = load_study(args.config, tuple(args.overrides))
        record = run_study(study, args.out, args.workers, args.ray, show_progress=not args.quiet, plots=args.plots,
                           seeds=args.seeds, settings=args.settings, methods=args.methods)
    except ConfigError as exc:
        print(f"bresa study: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # the second Ctrl-C
        print("bresa study: interrupted again: not waiting for the running jobs; the same command resumes the "
              "study from their last checkpoints", file=sys.stderr)
        return 130
    n_jobs = len(record["jobs"])
    stopped = sum(r["status"] == "interrupted" for r in record["jobs"])
    print(f"study {study.name}: {n_jobs} jobs ({record['ran'] - record['failed'] - stopped} run, "
          f"{record['skipped']} skipped, {record['failed']} failed{f', {stopped} interrupted' if stopped else ''}) "
          f"on {record['backend']} x{record['workers']} in {record['wall_s']:.1f} s -> {args.out}/study.json")
    if record["deferred"]:
        print(f"  {record['deferred']} training jobs of the other seeds, settings or methods (and their model tests) "
              f"left for a later run: the same command without --seeds, --settings or --methods runs them")
    for r in record["jobs"]:
        if r["status"] == "done":
            parts = ", ".join(f"{k.split('_')[0]} {r[k]:.0f} s" for k in TIMING_KEYS if k in r)
            print(f"  {r['job']:<40} {r['job_wall_s']:>8.1f} s" + (f"  ({parts})" if parts else ""))
        elif r["status"] == "failed":
            print(f"  {r['job']:<40} FAILED after {r['attempts']} attempts: {r['error']}", file=sys.stderr)
    if record["interrupted"]:
        print(f"bresa study: interrupted: {stopped} running jobs stopped at their last checkpoint, "
              f"{record['not_started']} not started; the same command resumes the study", file=sys.stderr)
        return 130
    return 1 if record["failed"] else 0


if __name__ == "__main__":
    sys.exit(main())
