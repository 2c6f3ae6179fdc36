"""How a worker process (a study's pool worker or Ray task, a seed of ``bresa train``) takes SIGINT.

SIGINT reaches a worker from a terminal's Ctrl-C (the whole process group), from the command that runs
it (``jobs.interrupt_children``) or, on Ray, from ``ray.cancel`` (which simulates one in the task's
process). A running job stops at once: this handler raises KeyboardInterrupt wherever the job is. With
Python's default handler in a Ray task, a study's cancelled jobs ran on to their end instead, in 2 of 2
runs of the Ray Ctrl-C test beside two busy processes (and in 2 of 4 clean runs of the suite); with a
handler of the task's own installed at its start (this one, or a diagnostic one that logged and raised)
they stopped in 16 of 16. Why the default one lost the interrupt is not established, and an exception
raised inside a C extension's call depends on that code to pass it on; so the handler also remembers the
signal, and the trainer (and the model test) ask ``requested()`` at each episode's end: a job whose
KeyboardInterrupt was lost stops there, after a checkpoint, and says where the signal found it.

A SIGINT to an idle worker (fewer jobs left than workers) is only remembered, without a traceback (the
default handler raised in the pool's queue wait, printed a traceback and the worker left the pool): the
next job handed to that worker stops before it starts.
"""
from __future__ import annotations

import ctypes
import multiprocessing
import os
import signal
import sys
import threading
import time
import traceback
from contextlib import contextmanager
from typing import Iterator


class Interrupted(Exception):
    """A job (or a seed of ``bresa train``) stopped by SIGINT; a rerun continues it from its last checkpoint."""


_job_running = False
_requested: str | None = None
"""Where the last SIGINT found this process (file:line in function), None if none came."""


def _on_sigint(signum, frame) -> None:
    global _requested
    where = traceback.extract_stack(frame, limit=1)[-1] if frame is not None else None
    _requested = f"{where.filename}:{where.lineno} in {where.name}" if where else "a C call"
    if _job_running:
        raise KeyboardInterrupt


def install(forget: bool = False) -> None:
    """Take SIGINT this way in this process: a pool's initializer (whose worker also stops when its command
    dies: ``_stop_when_orphaned``); a Ray task, first thing, with ``forget=True`` (a Ray worker process runs
    task after task; a signal for an earlier one is no longer meant)."""
    global _requested
    signal.signal(signal.SIGINT, _on_sigint)
    if forget:
        _requested = None
    else:
        threading.Thread(target=_stop_when_orphaned, daemon=True, name="orphan-watch").start()


ORPHAN_POLL_S, ORPHAN_GRACE_S = 0.5, 10.0


def _stop_when_orphaned() -> None:
    """A pool worker whose command died (``kill -9``) trained on, writing its seed's directory beside a
    resumed run, then waited for a next job for good (it holds both ends of the pool's pipes, so it never
    reads their end). Once its parent is gone: a SIGINT (the job stops; its last checkpoint stays), then
    after ``ORPHAN_GRACE_S`` the process ends."""
    parent = multiprocessing.parent_process()
    if parent is None:
        return
    while os.getppid() == parent.pid:
        time.sleep(ORPHAN_POLL_S)
    os.kill(os.getpid(), signal.SIGINT)
    time.sleep(ORPHAN_GRACE_S)
    os._exit(1)


PR_SET_PDEATHSIG = 1


def die_with_parent(signum: int = signal.SIGTERM) -> None:
    """Linux: ``signum`` to this process when the one that started it dies (a process that keeps no job, such
    as ``bresa train``'s queue manager, which stayed for good after a ``kill -9`` of the command, and
    ignores SIGINT). Elsewhere (no prctl), nothing."""
    try:
        if ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, int(signum)) != 0:
            return
    except (OSError, AttributeError):
        return
    parent = multiprocessing.parent_process()
    if parent is not None and os.getppid() != parent.pid:  # it died before the prctl: no signal would come
        os.kill(os.getpid(), signum)


def command_takes_ctrl_c() -> None:
    """A command's own SIGINT raises KeyboardInterrupt even where it was started with SIGINT ignored (as a
    shell script's background job is: Python then installs no handler, and a Ctrl-C or a launcher's SIGINT
    did nothing). From the main thread; a handler set by someone else stays."""
    if threading.current_thread() is threading.main_thread() and signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)


def requested() -> str | None:
    """Where a SIGINT found this worker since ``install``, None if none came (always None in a process that
    did not install this handler, such as a command that runs a job in its own process)."""
    return _requested


@contextmanager
def running() -> Iterator[None]:
    """A job runs: a SIGINT now raises KeyboardInterrupt (besides being remembered). An error that ends
    the job after a SIGINT is that interrupt, surfaced as another exception by C++ code it crossed:
    raised in ``torch.save``'s writer, a KeyboardInterrupt comes out as RuntimeError ("[enforce fail at
    inline_container.cc] unexpected pos"), which made a study's interrupted job a failed one."""
    global _job_running
    _job_running = True
    try:
        yield
    except Exception as exc:
        if _requested is not None:
            raise KeyboardInterrupt(f"SIGINT at {_requested}, surfaced as {type(exc).__name__}: {exc}") from exc
        raise
    finally:
        _job_running = False


@contextmanager
def job(name: str) -> Iterator[None]:
    """A worker runs the job ``name`` ("setting/method/seed_3", "seed 3"): one interrupted while idle does not
    start it; a SIGINT while it runs ends it as ``Interrupted`` (its last checkpoint stays for a rerun)."""
    if _requested is not None:
        raise Interrupted(f"{name} interrupted before it started")
    try:
        with running():
            yield
    except KeyboardInterrupt:
        raise Interrupted(f"{name} interrupted") from None


def stop(what: str) -> None:
    """Stop a job whose SIGINT did not: say where the signal found it and raise KeyboardInterrupt here (a
    point where ``what``, such as "seed 3 after episode 12 (checkpoint written)", can stop cleanly)."""
    print(f"SIGINT at {_requested} did not stop the job (its KeyboardInterrupt was lost there): {what} stops now",
          file=sys.stderr, flush=True)
    raise KeyboardInterrupt
