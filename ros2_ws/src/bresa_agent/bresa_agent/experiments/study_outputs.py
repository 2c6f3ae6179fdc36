"""What ``bresa study`` writes of its jobs, and reads back to resume: the study's files and their checks.

Per (setting, method), ``StudyGroup`` keeps the rows of its finished seeds and writes them as the
``summary.json`` of a ``bresa train`` run (so ``bresa compare``, ``bresa evaluate`` and ``bresa report`` read a
study as they read a run), knows whether its model test is done, and sums the perturbation test up in
``perturbation.json``. Per job, the ``*_record`` functions give the entry ``study.json`` lists (done, failed,
interrupted, or skipped as finished before); ``study_record`` is the whole ``study.json``, with every run of
the command so far. ``check_out`` and ``read_before`` refuse a study directory that is not this study's
before anything is written (a ConfigError: exit 2).
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any, Sequence

import yaml

from bresa_agent import atomic
from bresa_agent.config import ConfigError, load_saved_run
from bresa_agent.experiments.study_config import PerturbationTest, Study
from bresa_agent.out_dir import check_layout, check_out_dir, config_differences, keep_saved
from bresa_agent.overrides import sets_key
from bresa_agent.training.jobs import Job
from bresa_agent.training.run_records import TIMING_KEYS, best_of, read_record

INVOCATION_KEYS = ("started", "backend", "workers", "wall_s", "ran", "skipped", "failed", "interrupted", "code")
"""What ``study.json`` keeps of each run of the command (``invocations``; ``code``: the git commit and
``describe --dirty`` of the code that ran, the host and its CPU)."""
LEVEL_KEYS = ("runs", "successes", "violations", "reflexes", "ratio", "success_rate", "errors")
"""What ``perturbation.json`` keeps of each level's model test."""


class StudyGroup:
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
        """ConfigError where the group's directory holds a run of another config or layout; the run takes the
        saved ``KEPT_ON_RESUME`` values the study does not ``--set``, so that a resumed seed goes on as it began."""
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
        """``summary.json``: the rows of the finished seeds (in the study's seed order) and the failures."""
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
        from bresa_agent.training.model_test import default_out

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
            and done.get("deterministic", True) is True  # (a `bresa evaluate --stochastic` writes the same file)
            and done.get("env", []) == list(job.env_overrides)
        )

    def write_perturbation(self, pt: PerturbationTest, levels: Sequence[Job]) -> None:
        """``perturbation.json``: the levels done of the perturbation test (``levels``: its jobs, by force)."""
        from bresa_agent.training.model_test import default_out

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


def skipped_record(earlier: dict[str, dict[str, Any]], key: str, **now: Any) -> dict[str, Any]:
    """A job finished before: its record of an earlier run (``earlier``, by job key: host, timings), marked
    skipped for this run, with ``now``'s values."""
    kept = {k: v for k, v in earlier.get(key, {}).items() if k not in ("status", "attempts")}
    return {**kept, "job": key, "status": "skipped", "attempts": 0, **now}


def stopped_record(key: str, attempts: int, t0: float | None) -> dict[str, Any]:
    """A job that Ctrl-C stopped (``t0``: when it started, None where it never ran)."""
    return {
        "job": key,
        "status": "interrupted",
        "attempts": attempts,
        **({"job_wall_s": round(time.perf_counter() - t0, 2)} if t0 is not None else {}),
    }


def failed_record(key: str, attempts: int, why: str, t0: float) -> dict[str, Any]:
    """A job that raised on its last attempt (``why``: the error's one line)."""
    return {
        "job": key,
        "status": "failed",
        "attempts": attempts,
        "error": why,
        "job_wall_s": round(time.perf_counter() - t0, 2),
    }


CODE_KEYS = ("commit", "describe")
"""What a finished job's record and its summary row keep of the code it ran at (``code_version``: the git
commit and ``git describe --always --dirty``); optional when read (rows written before have none)."""


def code_of(code: dict[str, Any] | None) -> dict[str, Any]:
    """``CODE_KEYS`` of ``code`` that it has (none outside a git checkout, where they are None)."""
    return {k: code[k] for k in CODE_KEYS if code and code.get(k) is not None}


def done_record(key: str, attempts: int, res: dict[str, Any], code: dict[str, Any] | None = None) -> dict[str, Any]:
    """A job that finished (``res``: what ``run_job`` returned): its wall times, host and phase timings, and
    the commit of the code it ran at (``code``: the study's ``code_version``)."""
    return {
        "job": key,
        "status": "done",
        "attempts": attempts,
        "wall_s": res["result"].get("wall_s"),
        "job_wall_s": res["job_wall_s"],
        "host": res["host"],
        **{k: res["result"][k] for k in TIMING_KEYS if k in res["result"]},
        **code_of(code),
    }


def study_record(
    study: Study,
    out: Path,
    backend,
    groups: dict[tuple[str, str], StudyGroup],
    records: dict[str, dict[str, Any]],
    counts: dict[str, int],
    interrupted: bool,
    before: dict[str, Any],
    times: tuple[float, float],
    code: dict[str, Any],
) -> dict[str, Any]:
    """The study record (``out/study.json``): this run's counts, every run of the command so far (``before``'s
    and this one: a resumed study's wall time is their sum) and each job's record. ``times``: when this run
    started, by ``time.perf_counter()`` and by ``time.time()``."""
    started, t_started = times
    jobs = sorted(records.values(), key=lambda r: r["job"])
    record = {
        "study": study.name,
        "task": study.task,
        "out": str(out),
        "backend": backend.name,
        "workers": backend.workers,
        "wall_s": round(time.perf_counter() - started, 2),
        "ran": sum(r["status"] != "skipped" for r in jobs),
        "skipped": sum(r["status"] == "skipped" for r in jobs),
        "failed": sum(r["status"] == "failed" for r in jobs),
        "retried": counts["retried"],
        "interrupted": interrupted,
        "not_started": counts["not_started"],
        "deferred": sum(len(g.deferred) for g in groups.values()),
        "code": code,
    }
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


def check_out(study: Study, out: Path) -> None:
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


def read_before(out: Path) -> dict[str, Any]:
    """The study record of the earlier runs of the command in ``out`` ({} for none), or ConfigError."""
    before = read_record(out / "study.json", json.loads) if (out / "study.json").is_file() else {}
    if not isinstance(before, dict) or not isinstance(before.get("jobs", []), list):
        raise ConfigError(f"{out / 'study.json'} is not a study record; move it away (or choose another --out)")
    return before
