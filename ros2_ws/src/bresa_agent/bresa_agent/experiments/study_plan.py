"""The jobs of one run of ``bresa study``: which there are, which are done, and in what order they come.

A study's jobs are its training jobs, one per (setting, method, seed), and, per (setting, method) that the
study's ``model_test`` names, the model test of its best seed and, with ``perturbation_test``, the same
test again per push force. A model test depends on every seed of its group: it is queued only when the
group's training is complete (``StudyRunner`` asks when a seed finishes), and where the best seed's
checkpoint is not in the study directory (its seeds were taken from ``--results``), that seed is trained
again first. ``--seeds``, ``--settings`` and ``--methods`` defer the other training jobs, and the model
tests that wait for them, to a later run.
"""

from __future__ import annotations

from collections import deque
from pathlib import Path
from typing import Any

from bresa_agent.experiments.study_config import Study
from bresa_agent.experiments.study_outputs import StudyGroup, skipped_record
from bresa_agent.training.jobs import Job
from bresa_agent.training.run_records import best_seed


class JobGraph:
    """The jobs of a study's groups for this run: ``chosen`` (the seeds, settings and methods to train now)
    and ``earlier`` (the job records of the earlier runs, by key) say which to queue and which were done."""

    def __init__(
        self,
        study: Study,
        out: Path,
        groups: dict[tuple[str, str], StudyGroup],
        chosen: tuple[set, set, set],
        earlier: dict[str, dict[str, Any]],
    ):
        self.study, self.out, self.groups, self.earlier = study, out, groups, earlier
        self.chosen, self.chosen_settings, self.chosen_methods = chosen
        mt = study.model_test
        self.tests = [
            g
            for g in groups.values()  # of the chosen settings and methods: the others wait, as training
            if mt
            and g.method in mt.methods
            and g.setting.name in self.chosen_settings
            and g.method in self.chosen_methods
        ]
        """The groups whose model test this run may start."""

    def train_job(self, g: StudyGroup, seed: int) -> Job:
        """The job that trains ``seed`` of the group (its offline tuples shared in ``out/offline``)."""
        return Job("train", g.setting.name, g.method, seed, g.run, str(g.dir), str(self.out / "offline"))

    def test_jobs(self, g: StudyGroup) -> list[Job]:
        """The group's model test and, with ``perturbation_test``, its levels (the same test, pushed)."""
        mt, pt = self.study.model_test, self.study.perturbation_test

        def evaluate(episodes: int, env_overrides: tuple[str, ...] = ()) -> Job:
            return Job(
                "evaluate",
                g.setting.name,
                g.method,
                -1,
                g.run,
                str(g.dir),
                episodes=episodes,
                test_seed=mt.test_seed,
                env_overrides=env_overrides,
            )

        return [evaluate(mt.episodes)] + [evaluate(pt.episodes, pt.overrides(f)) for f in (pt.forces if pt else ())]

    def plan(self, records: dict[str, dict[str, Any]]) -> deque[Job]:
        """The unfinished training jobs to queue, seed-major (a study stopped part-way has like-for-like seeds
        of every group); the finished ones go into ``records`` as skipped, and each group counts its tests
        to come."""
        queue: deque[Job] = deque()
        for seed in self.study.seeds:
            for g in self.groups.values():
                job = self.train_job(g, seed)
                if seed in g.rows:
                    records[job.key] = skipped_record(
                        self.earlier,
                        job.key,
                        wall_s=g.rows[seed].get("wall_s"),
                        job_wall_s=g.rows[seed].get("job_wall_s"),
                    )
                elif (
                    seed not in self.chosen
                    or g.setting.name not in self.chosen_settings
                    or g.method not in self.chosen_methods
                ):
                    g.deferred.add(seed)
                else:
                    g.pending.add(seed)
                    queue.append(job)
        for g in self.tests:
            if g.deferred:
                continue  # its tests wait for every seed
            g.counted = len(self.test_jobs(g)) if g.pending or not g.rows else len(self.todo_tests(g, records))
        return queue

    def todo_tests(self, g: StudyGroup, records: dict[str, dict[str, Any]]) -> list[Job]:
        """The group's tests not done (those done go into ``records`` as skipped)."""
        todo = []
        for job in self.test_jobs(g):
            if g.test_done(job):
                records[job.key] = skipped_record(self.earlier, job.key)
            else:
                todo.append(job)
        return todo

    def retrain_first(self, g: StudyGroup, todo: list[Job]) -> int | None:
        """The seed to train again before the tests ``todo``: the best seed where its checkpoint is not in the
        study directory (a seed taken from ``--results``) and it was not trained again already; else None."""
        seed = best_seed(g.dir) if todo else None
        if seed is not None and not (g.dir / f"seed_{seed}" / "checkpoint.pt").is_file() and seed not in g.retrained:
            return seed
        return None
