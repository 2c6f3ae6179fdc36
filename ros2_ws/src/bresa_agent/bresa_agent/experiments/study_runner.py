"""Running the jobs of one run of ``bresa study`` on a backend: retries, Ctrl-C, the progress bar.

``StudyRunner`` takes the jobs ``JobGraph`` plans, keeps the backend's workers (a spawn process pool or Ray
tasks, ``training.jobs``) busy with them, retries a job that raises once (a pool worker that died counts as
a failed attempt), records every job as it ends (``study_outputs``), exports it (``--results``), and queues a
group's model tests once its training is complete. The first Ctrl-C starts no more jobs and stops the
running ones at their last checkpoint; the second stops them at once.
"""

from __future__ import annotations

import sys
import time
import traceback
from collections import deque
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any

import yaml

from bresa_agent import atomic
from bresa_agent.experiments.study_commit import ResultsFolder
from bresa_agent.experiments.study_config import Study
from bresa_agent.experiments.study_outputs import (
    StudyGroup,
    code_of,
    done_record,
    failed_record,
    stopped_record,
    study_record,
)
from bresa_agent.experiments.study_plan import JobGraph
from bresa_agent.out_dir import begin_run_dir
from bresa_agent.training.jobs import INTERRUPT_AGAIN_S, CtrlC, Interrupted, Job, Reinterrupt


class WorkerLost(Exception):
    """A job whose pool worker process died under it (killed, out of memory)."""


MAX_ATTEMPTS = 2
"""A job that raises is retried once."""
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


class StudyRunner:
    """One run of ``bresa study``: its jobs planned, run on a backend, recorded."""

    def __init__(
        self,
        study: Study,
        out: Path,
        groups: dict[tuple[str, str], StudyGroup],
        backend,
        before: dict[str, Any],
        chosen: tuple[set, set, set],
        results: ResultsFolder | None,
        code: dict[str, Any] | None = None,
    ):
        self.study, self.out, self.groups, self.backend, self.before = study, out, groups, backend, before
        self.results = results
        self.code = code
        """The code the study runs (``code_version``): each finished job's record and row keep its commit."""
        earlier = {j.get("job"): j for j in before.get("jobs", []) if isinstance(j, dict)}
        self.graph = JobGraph(study, out, groups, chosen, earlier)
        self.records: dict[str, dict[str, Any]] = {}
        self.queue: deque[Job] = deque()
        self.attempts: dict[str, int] = {}
        self.inflight: dict[Any, tuple[Job, float]] = {}
        self.counts = {"done": 0, "failed": 0, "retried": 0, "interrupted": 0, "not_started": 0}
        self.ctrl_c, self.reinterrupt, self.said = CtrlC(), Reinterrupt(), False
        self.bar = None
        self.last_shown: tuple[dict[str, Any], int] | None = None
        self.episodes, self.counted_jobs, self.episodes_counted = "", [], -EPISODES_POLL_S

    def plan(self) -> None:
        """Queue the unfinished training jobs (``JobGraph.plan``); count the tests to come."""
        self.queue.extend(self.graph.plan(self.records))

    def count(self, g: StudyGroup, expected: int, added: int = 0) -> None:
        """The bar's total: ``added`` jobs queued now and ``expected`` tests to come instead of ``g.counted``."""
        if self.bar:
            self.bar.total += added + expected - g.counted
        g.counted = expected

    def start_tests(self, g: StudyGroup) -> None:
        """The group's training is complete: queue its tests not done, or first train its best seed again
        where its checkpoint is not in the study directory (a seed taken from ``--results``)."""
        todo = self.graph.todo_tests(g, self.records)
        seed = self.graph.retrain_first(g, todo)
        if seed is not None:
            self.say(
                f"the model test of {g.setting.name}/{g.method} needs its best seed {seed}'s checkpoint, which "
                f"{g.dir} does not hold (its results came from --results): training seed {seed} again "
                "(seeded as before) first"
            )
            g.retrained.add(seed)
            g.rows.pop(seed)
            g.write()
            g.pending.add(seed)
            self.records.pop(self.graph.train_job(g, seed).key, None)
            self.queue.append(self.graph.train_job(g, seed))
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
        """Write the study's files, run every queued job (and the tests they complete) to its end or to
        Ctrl-C, and close the backend (at the second Ctrl-C without waiting for the running jobs)."""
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
                    total=len(self.queue) + sum(g.counted for g in self.graph.tests),
                    desc=f"study {self.study.name}",
                    unit="job",
                    dynamic_ncols=True,
                )
            for g in self.graph.tests:  # groups whose training was complete already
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
        """Keep every worker busy while jobs are queued, and take each job as it ends."""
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
        """After Ctrl-C: the queued jobs are not started, and running ones still running after
        ``INTERRUPT_AGAIN_S`` are interrupted again."""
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
        if (
            job.kind == "train"
            and not g.pending
            and not g.deferred
            and g in self.graph.tests
            and self.ctrl_c.at is None
        ):
            if not g.rows:
                self.say(f"no model test of {g.setting.name}/{g.method}: no seed finished")
                self.count(g, 0)
            else:
                self.start_tests(g)

    def stopped(self, job: Job, t0: float | None) -> None:
        """A job that Ctrl-C stopped: recorded as interrupted (the rerun resumes it)."""
        self.counts["interrupted"] += 1
        self.records[job.key] = stopped_record(job.key, self.attempts[job.key], t0)

    def failed(self, job: Job, g: StudyGroup, failure: Exception, t0: float) -> bool:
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
        self.records[job.key] = failed_record(job.key, self.attempts[job.key], why, t0)
        if job.kind == "train":
            g.failed[job.seed] = why
            g.pending.discard(job.seed)
            g.write()
        return True

    def done(self, job: Job, g: StudyGroup, res: dict[str, Any]) -> None:
        """A job that finished: recorded, its row or model test written, and exported (``--results``)."""
        self.counts["done"] += 1
        self.records[job.key] = done_record(job.key, self.attempts[job.key], res, self.code)
        if job.kind == "train":
            if job.seed in g.retrained and job.seed in g.taken:
                self.say(g.compare_retrained(job.seed, res["result"]))
            g.rows[job.seed] = {**res["result"], "job_wall_s": res["job_wall_s"], **code_of(self.code)}
            g.failed.pop(job.seed, None)
            g.pending.discard(job.seed)
            g.write()
            what = f"{g.setting.name}/{g.method} seed {job.seed}"
        else:
            from bresa_agent.training.model_test import default_out

            atomic.write_json(g.dir / default_out(None, job.env_overrides), res["result"])
            what = f"{g.setting.name}/{g.method} model test"
            if job.env_overrides:
                g.write_perturbation(self.study.perturbation_test, self.graph.test_jobs(g)[1:])
                what = f"{g.setting.name}/{g.method} perturbation test, {', '.join(job.env_overrides)}"
        if self.results:
            self.results.keep(what, self.say)

    def record(self, started: float, t_started: float, code: dict[str, Any]) -> dict[str, Any]:
        """The study record (``out/study.json``) of this run so far (``study_outputs.study_record``)."""
        return study_record(
            self.study,
            self.out,
            self.backend,
            self.groups,
            self.records,
            self.counts,
            self.ctrl_c.at is not None,
            self.before,
            (started, t_started),
            code,
        )
