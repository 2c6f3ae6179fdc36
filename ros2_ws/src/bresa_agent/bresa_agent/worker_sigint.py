"""How a process that runs jobs (a study's pool worker or Ray task, a seed of ``bresa train``, the model
test's episodes) takes SIGINT: the handler records the request and the job stops at its next safe point.

SIGINT reaches a worker from a terminal's Ctrl-C (the whole process group), from the command that runs
it (``jobs.interrupt_children``) or, on Ray, from ``ray.cancel`` (which simulates one in the task's
process). The handler raises nothing. A KeyboardInterrupt raised from a signal handler comes out wherever
the main thread is: inside llvmlite's ctypes callback (numba's object cache) Python printed "Exception
ignored on calling ctypes callback function" and a traceback, inside ``torch.save``'s C++ writer it came
out as a RuntimeError, and a Ray task's was lost (the job ran on to its end). Instead the job asks at its
safe points: ``safe_point()`` between the decisions of an episode, the pretraining steps and the offline
data's starts raises KeyboardInterrupt there (the episode in progress is dropped, the last checkpoint
stays), and the trainer and the model test look at ``requested()`` after each episode, where they write
what they have before ``stop()``.

A SIGINT to an idle worker (fewer jobs left than workers) is only recorded: the next job handed to that
worker stops before it starts. A command that runs a job in its own process (``bresa evaluate --workers
1``) takes SIGINT the same way while the job runs (``in_this_process``), except that a second SIGINT
raises KeyboardInterrupt at once, a way out of a job that reaches no safe point.
"""

from __future__ import annotations

import ctypes
import multiprocessing
import multiprocessing.context
import os
import signal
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
_second_raises = False
"""A command's own process (``in_this_process``): a SIGINT after the first raises KeyboardInterrupt."""


def _on_sigint(signum, frame) -> None:
    global _requested
    if _second_raises and _requested is not None:
        raise KeyboardInterrupt
    where = traceback.extract_stack(frame, limit=1)[-1] if frame is not None else None
    _requested = f"{where.filename}:{where.lineno} in {where.name}" if where else "a C call"


class _BlockedProcess(multiprocessing.context.SpawnProcess):
    def start(self) -> None:
        blocked = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        try:
            super().start()
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, blocked)


class _BlockedSpawn(multiprocessing.context.SpawnContext):
    Process = _BlockedProcess


def spawn_context() -> multiprocessing.context.SpawnContext:
    """The spawn context of a pool whose initializer is ``install``: its workers start with SIGINT blocked
    (a signal mask is inherited through exec), so that a Ctrl-C while one imports its modules stays
    pending until ``install`` takes it, instead of a KeyboardInterrupt and a traceback in the middle of an
    import. The command's own SIGINT goes on to its other threads meanwhile (Python's resource tracker
    is started the same way)."""
    return _BlockedSpawn()


def install(forget: bool = False) -> None:
    """Take SIGINT this way in this process: a pool's initializer (whose worker also stops when its command
    dies: ``_stop_when_orphaned``); a Ray task, first thing, with ``forget=True`` (a Ray worker process runs
    task after task; a signal for an earlier one is no longer meant). A SIGINT held back by
    ``spawn_context`` comes now, and is recorded."""
    global _requested
    signal.signal(signal.SIGINT, _on_sigint)
    if forget:
        _requested = None
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    if not forget:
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


def safe_point() -> None:
    """Where a running job may stop: KeyboardInterrupt if a SIGINT came since it started (or since
    ``install``), else nothing. Outside ``running()`` (a job called directly), nothing: such a caller stops
    at an episode's end (``requested``)."""
    if _requested is not None and _job_running:
        raise KeyboardInterrupt(f"SIGINT at {_requested}")


@contextmanager
def running() -> Iterator[None]:
    """A job runs: a SIGINT now stops it at its next ``safe_point``."""
    global _job_running
    _job_running = True
    try:
        yield
    finally:
        _job_running = False


@contextmanager
def in_this_process() -> Iterator[None]:
    """A job runs in the command's own process: a SIGINT is recorded and stops it at its next
    safe point (KeyboardInterrupt, which the command reports as its interruption), a second one raises
    KeyboardInterrupt at once. The handler before it is put back after. From another thread than the
    main one (no signal comes there), only ``running()``."""
    global _requested, _second_raises
    if threading.current_thread() is not threading.main_thread():
        with running():
            yield
        return
    previous = signal.signal(signal.SIGINT, _on_sigint)
    _requested, _second_raises = None, True
    try:
        with running():
            yield
    finally:
        signal.signal(signal.SIGINT, previous)
        _requested, _second_raises = None, False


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
    """Stop a job whose SIGINT came at a point where ``what`` (such as "seed 3 after episode 12 (checkpoint
    written)") can stop cleanly: KeyboardInterrupt saying so."""
    raise KeyboardInterrupt(f"SIGINT at {_requested}: {what} stops")
