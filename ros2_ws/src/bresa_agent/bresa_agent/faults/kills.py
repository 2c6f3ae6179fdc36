"""SIGKILL and SIGINT at seeded random moments of ``bresa train``, ``study`` and ``evaluate``, then the
resume (``--resume``; a study's rerun of the same command), held against an uninterrupted run of the same
command: every result file equal bit for bit (``faults.results``).

SIGKILL goes to the command alone, as ``kill -9 PID`` or the kernel's OOM killer sends it: its workers must
end with it (a worker left training would race the resume). SIGINT goes to the command's process group, as
a terminal's Ctrl-C: exit 130 (0 where the command had finished), no traceback. The moments are drawn,
seeded, from the uninterrupted run's progress: a row of its progress CSV (the episodes; 0: the start-up, the
offline data and the pretraining), then a time within what that stretch took it, so that they fall in each
part of the run, checkpoint writes included."""

from __future__ import annotations

import shutil
import signal
import time
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import yaml

from bresa_agent.faults import Context, Fault, Row
from bresa_agent.faults.procs import SMALL_NAV, Started, bresa, csv_rows, no_traceback, run, sets, train_nav
from bresa_agent.faults.results import differences, digest

TRAIN_EPISODES = (4, 10)
"""Episodes of the faulted training (quick, full)."""
TEST_EPISODES = (8, 16)
"""Episodes of the faulted model test (quick, full)."""
STOP_TIMEOUT_S = 120.0
WORKERS_GONE_S = 30.0
"""How long a killed command's workers may outlive it."""


@dataclass(frozen=True)
class Prepared:
    """One command under a fault, in a directory of its own: the command, its resume, and where its results are."""

    command: list[str]
    resume: list[str]
    results: Path
    progress: Path
    """The CSV whose rows say how far it had come when the signal came."""


def _train(ctx: Context, d: Path) -> Prepared:
    out = d / "run"
    episodes = ctx.trials(*TRAIN_EPISODES)
    cmd = train_nav(out, episodes, *sets(["checkpoint_every=1"]))
    return Prepared(cmd, [*cmd, "--resume"], out, out / "seed_0" / "episodes.csv")


def _study(ctx: Context, d: Path) -> Prepared:
    config = d / "faults_study.yaml"
    config.write_text(
        yaml.safe_dump(
            {
                "study": "faults",
                "task": "nav",
                "episodes": ctx.trials(*TRAIN_EPISODES),
                "seeds": 1,
                "methods": ["bresa"],
                "set": [*SMALL_NAV, "checkpoint_every=1"],
                "settings": [{"name": "default", "set": []}],
                "model_test": {"episodes": 2, "methods": ["bresa"], "test_seed": 10000},
            },
            sort_keys=False,
        )
    )
    out = d / "out"
    cmd = bresa("study", str(config), "--out", str(out), "--workers", "1", "--quiet")
    return Prepared(cmd, cmd, out, out / "default" / "bresa" / "seed_0" / "episodes.csv")


def _evaluate(ctx: Context, d: Path) -> Prepared:
    trained = reference(ctx, "train").results
    run_dir = d / "run"
    shutil.copytree(trained, run_dir, ignore=shutil.ignore_patterns("evaluate*"))
    cmd = bresa(
        "evaluate",
        "--run",
        str(run_dir),
        "--episodes",
        str(ctx.trials(*TEST_EPISODES)),
        "--record",
        "0",
        "--stochastic",
    )
    return Prepared(cmd, [*cmd, "--resume"], run_dir, run_dir / "evaluate" / "episodes.csv")


SUBJECTS: dict[str, Callable[[Context, Path], Prepared]] = {"train": _train, "study": _study, "evaluate": _evaluate}


@dataclass(frozen=True)
class Reference:
    results: Path
    digest: dict[str, str]
    wall_s: float
    row_s: tuple[float, ...]
    """When each row of its progress CSV appeared (s after its start; the first: the end of the start-up, the
    offline data and the pretraining)."""

    @property
    def rows(self) -> int:
        return len(self.row_s)

    def stretch(self, rows: int) -> float:
        """s from the moment it had ``rows`` rows to its next row (its end, after the last)."""
        ends = (0.0, *self.row_s, self.wall_s)
        return ends[rows + 1] - ends[rows]


def reference(ctx: Context, name: str) -> Reference:
    """The uninterrupted run of ``name`` (made once per catalogue run)."""

    def make() -> Reference:
        prepared = SUBJECTS[name](ctx, ctx.scratch(f"{name}_reference"))
        proc = Started(prepared.command, prepared.results.parent / "reference.log", ctx.domain, stdout_too=True)
        row_s: list[float] = []
        try:
            deadline = time.monotonic() + 600.0
            while proc.alive() and time.monotonic() < deadline:
                row_s += [proc.wall_s()] * (csv_rows(prepared.progress) - len(row_s))
                time.sleep(0.005)
            code = proc.wait(1.0)
        finally:
            proc.kill_group()
        row_s += [proc.wall_s()] * (csv_rows(prepared.progress) - len(row_s))
        if code != 0 or not row_s:
            raise RuntimeError(f"the uninterrupted {name} exited {code}: {proc.text()[-300:]!r}")
        return Reference(prepared.results, digest(prepared.results), proc.wall_s(), tuple(row_s))

    return ctx.once(f"kills/{name}", make)


@dataclass(frozen=True)
class Moment:
    """When a signal comes: once the progress CSV has ``rows`` rows (0: from the start), ``after_s`` later."""

    rows: int
    after_s: float


def moments(ctx: Context, name: str, ref: Reference, n: int) -> list[Moment]:
    """``n`` seeded moments: a row of the uninterrupted run drawn (0: the start-up, the offline data and the
    pretraining before the first episode; the last: its tail), then a time within what the stretch from that
    row to the next took it."""
    rng = np.random.default_rng([ctx.seed, zlib.crc32(name.encode())])
    drawn = []
    for _ in range(n):
        rows = int(rng.integers(0, ref.rows + 1))  # (the last: the tail, its summary, plots, a model test)
        drawn.append(Moment(rows, float(rng.uniform()) * ref.stretch(rows)))
    return sorted(drawn, key=lambda m: (m.rows, m.after_s))


def _trial(ctx: Context, name: str, sig: signal.Signals, k: int, at: Moment, ref: Reference) -> tuple[bool, str]:
    """One signal at ``at`` and the resume; (passed, what happened in a few words)."""
    d = ctx.scratch(f"{name}_{sig.name}_{k}")
    prepared = SUBJECTS[name](ctx, d)
    proc = Started(prepared.command, d / "interrupted.log", ctx.domain)
    try:
        ended_first = _wait_for_rows(proc, prepared.progress, at.rows) or _sleep_unless_ended(proc, at.after_s)
        done_rows = csv_rows(prepared.progress)
        proc.signal(sig, group=sig == signal.SIGINT)
        code = proc.wait(STOP_TIMEOUT_S)
        gone = proc.group_gone(WORKERS_GONE_S)
    finally:
        proc.kill_group()
    err = proc.text()
    # a SIGINT that finds the command done, in the interpreter's exit (whose handlers are the defaults by
    # then), ends it as the signal does: its results are whole already
    finished = not differences(ref.digest, digest(prepared.results))
    resumed = run(prepared.resume, d / "resume.log", ctx.domain)
    differ = differences(ref.digest, digest(prepared.results))
    expected_codes = (
        (0, -signal.SIGKILL) if sig == signal.SIGKILL else (0, 130, *([-signal.SIGINT] if finished else []))
    )
    problems = [
        *([] if code in expected_codes else [f"exit {code}"]),
        *([] if gone else [f"workers outlived it by {WORKERS_GONE_S:g} s"]),
        *([] if sig == signal.SIGKILL or no_traceback(err) else ["a traceback"]),
        *([] if resumed.code == 0 else [f"the resume exited {resumed.code}: {resumed.err[-200:]!r}"]),
        *([] if no_traceback(resumed.err) else ["a traceback in the resume"]),
        *([] if not differ else [f"differs in {', '.join(differ[:3])}"]),
    ]
    where = "after it ended" if ended_first else f"{at.after_s:.1f} s after row {at.rows}, {done_rows} rows done"
    where += ", in its exit" if finished and code == -signal.SIGINT else ""
    return not problems, where + (f": {'; '.join(problems)}" if problems else "")


def _wait_for_rows(proc: Started, progress: Path, rows: int) -> bool:
    """Wait until ``progress`` has ``rows`` rows; True where the command ended before."""
    while csv_rows(progress) < rows:
        if not proc.alive():
            return True
        time.sleep(0.005)
    return False


def _sleep_unless_ended(proc: Started, seconds: float) -> bool:
    """Sleep ``seconds``; True where the command ended before."""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if not proc.alive():
            return True
        time.sleep(0.01)
    return False


WHAT = {
    "train": "`bresa train` (nav, 1 seed, {episodes} episodes, a checkpoint after each)",
    "study": "`bresa study` (nav, 1 job of {episodes} episodes, a checkpoint after each, then a 2-episode model test)",
    "evaluate": "`bresa evaluate` ({tests} stochastic test episodes of a trained run)",
}
RESUME = {"train": "--resume", "study": "the same command again", "evaluate": "--resume"}


def kill_and_resume(name: str, sig: signal.Signals) -> Callable[[Context], Row]:
    def fault(ctx: Context) -> Row:
        ref = reference(ctx, name)
        n = ctx.trials(1, 3)
        outcomes = [
            _trial(ctx, name, sig, k, at, ref) for k, at in enumerate(moments(ctx, f"{name}/{sig.name}", ref, n))
        ]
        what = WHAT[name].format(episodes=ctx.trials(*TRAIN_EPISODES), tests=ctx.trials(*TEST_EPISODES))
        to = "to the command alone (kill -9)" if sig == signal.SIGKILL else "to its process group (Ctrl-C)"
        ends = (
            "it and its workers end"
            if sig == signal.SIGKILL
            else "exit 130 (0 had it ended; the signal's own in its exit, its results whole), no traceback"
        )
        passed = sum(ok for ok, _ in outcomes)
        return Row(
            "",
            f"{sig.name} {to} of {what} at seeded moments (a row of its {ref.rows}, or its start-up, then a time "
            f"within it), then {RESUME[name]}",
            n,
            f"{ends}; the resume exits 0 and its results equal an uninterrupted run's bit for bit "
            f"({len(ref.digest)} files: CSVs, JSON less wall times, checkpoints' tensors and RNG states)",
            f"{passed}/{n} equal; " + "; ".join(why for _, why in outcomes),
            passed == n,
        )

    return fault


FAULTS = [
    Fault(f"{name}: {sig.name}, then {RESUME[name]}", kill_and_resume(name, sig), "kills")
    for name in SUBJECTS
    for sig in (signal.SIGKILL, signal.SIGINT)
]
