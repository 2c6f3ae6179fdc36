"""SIGINT in a worker process (``bresa_agent.worker_sigint``), with real spawn workers and the real trainer:
the handler raises nothing (not inside a C library's callback, not inside ``torch.save``), a running job
stops at its next safe point, a training called outside a job stops at its next episode's end with a
checkpoint, and an idle worker's SIGINT prints nothing and stops the next job before it starts."""

import csv
import multiprocessing as mp
import os
import time
from concurrent.futures import ProcessPoolExecutor

import pytest
import torch

from bresa_agent import worker_sigint
from bresa_agent.training.jobs import Interrupted, Job, interrupt_children, run_job
from bresa_agent.training.seed_run import train_seed

from agent_test_helpers import wait_until


def _rows(path):
    if not path.is_file():
        return []
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_a_sigint_outside_a_job_stops_training_at_the_episode_end_with_a_checkpoint(tmp_path, small_run, capfd):
    """``train_seed`` in a worker with the handler installed but outside ``running()``: the SIGINT is only
    recorded. The seed stops after the episode it was in, with a checkpoint of exactly the episodes in its
    ``episodes.csv`` (none is written otherwise here), and says where it stopped."""
    run = small_run(episodes=400, extra=["checkpoint_every=1000"])
    seed_dir = tmp_path / "seed_0"
    with ProcessPoolExecutor(
        max_workers=1, mp_context=mp.get_context("spawn"), initializer=worker_sigint.install
    ) as pool:
        future = pool.submit(train_seed, run, 0, seed_dir)
        wait_until(lambda: len(_rows(seed_dir / "episodes.csv")) >= 2 or future.done(), 120, "two episodes")
        interrupt_children()
        stopped = future.exception(timeout=60)
    assert isinstance(stopped, KeyboardInterrupt), stopped
    rows = _rows(seed_dir / "episodes.csv")
    kept = torch.load(seed_dir / "checkpoint.pt", weights_only=False)["rows"]
    assert 2 <= len(kept) < 400 and [r["episode"] for r in kept] == [int(r["episode"]) for r in rows]
    assert f"seed 0 after episode {len(kept)} (checkpoint written) stops" in str(stopped), stopped
    err = capfd.readouterr().err
    assert "Traceback" not in err and "Exception ignored" not in err, err


def test_a_sigint_stops_a_running_job_between_two_decisions_with_its_last_checkpoint(tmp_path, small_run, capfd):
    """A training job (``run_job``) in a pool worker: a SIGINT ends it as ``Interrupted`` within an episode
    (at a safe point, never at a random bytecode), its ``checkpoint.pt`` whole and no further than its
    ``episodes.csv``; nothing is printed."""
    run = small_run(episodes=400, extra=["checkpoint_every=1"])
    group = tmp_path / "group"
    with ProcessPoolExecutor(
        max_workers=1, mp_context=mp.get_context("spawn"), initializer=worker_sigint.install
    ) as pool:
        future = pool.submit(run_job, Job("train", "s", "bresa", 0, run, str(group)))
        rows_path = group / "seed_0" / "episodes.csv"
        wait_until(lambda: len(_rows(rows_path)) >= 2 or future.done(), 120, "two episodes")
        interrupt_children()
        with pytest.raises(Interrupted, match="s/bresa/seed_0 interrupted"):
            future.result(timeout=60)
    kept = torch.load(group / "seed_0" / "checkpoint.pt", weights_only=False)["rows"]
    assert 2 <= len(kept) <= len(_rows(rows_path)) < 400
    err = capfd.readouterr().err
    assert "Traceback" not in err and "Exception ignored" not in err, err


def test_an_idle_worker_says_nothing_and_starts_no_job_after_a_sigint(small_run, capfd):
    """SIGINT reaches every pool worker, idle ones too: an idle worker prints no traceback and stays in the
    pool, and a job handed to it afterwards stops before it starts (``Interrupted``), so that the study's
    Ctrl-C stops it like the running ones."""
    with ProcessPoolExecutor(
        max_workers=2, mp_context=mp.get_context("spawn"), initializer=worker_sigint.install
    ) as pool:
        pids = {pool.submit(os.getpid).result(timeout=60) for _ in range(4)}
        interrupt_children()
        time.sleep(0.5)
        assert pool.submit(os.getpid).result(timeout=30) in pids  # still in the pool: no worker died
        with pytest.raises(Interrupted, match="interrupted before it started"):
            pool.submit(run_job, Job("train", "s", "bresa", 0, small_run(), "/nonexistent")).result(timeout=30)
    assert "Traceback" not in capfd.readouterr().err


_CALLBACK_SIGNALLED = """
import ctypes, os, signal, sys
from bresa_agent import worker_sigint

if sys.argv[1] == "worker_sigint":
    worker_sigint.install(forget=True)
libc = ctypes.CDLL(None)
compare = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.POINTER(ctypes.c_int), ctypes.POINTER(ctypes.c_int))
sent = []

def by_value(a, b):
    if not sent:
        sent.append(os.kill(os.getpid(), signal.SIGINT))
        for _ in range(1000):  # the handler runs at a loop's jump: here, inside the callback
            pass
    return a[0] - b[0]

values = (ctypes.c_int * 5)(5, 3, 4, 1, 2)
with worker_sigint.running():
    libc.qsort(values, len(values), ctypes.sizeof(ctypes.c_int), compare(by_value))
    print("sorted", list(values), "requested", worker_sigint.requested(), flush=True)
    try:
        worker_sigint.safe_point()
    except KeyboardInterrupt as stopped:
        print("stopped:", stopped, flush=True)
"""
"""SIGINT to a process while a ctypes callback runs under C code (libc's ``qsort`` calls it), as llvmlite's
object cache callback runs under numba's compiler: Python runs the handler there."""


@pytest.mark.parametrize("handler", ["worker_sigint", "default"])
def test_a_sigint_inside_a_ctypes_callback_prints_nothing_and_stops_the_job_after_it(handler):
    """The handler raises nothing inside a C library's callback: the C call finishes right, nothing is
    printed, and the job stops at its next safe point. With Python's own handler (what ``worker_sigint``
    avoids, so that this test can fail) the KeyboardInterrupt raised in the callback is printed as
    "Exception ignored on calling ctypes callback function" with a traceback, the callback's result is
    lost (the sort comes out wrong) and so is the interrupt."""
    import subprocess
    import sys

    done = subprocess.run(
        [sys.executable, "-c", _CALLBACK_SIGNALLED, handler], capture_output=True, text=True, timeout=120
    )
    if handler == "default":  # the callback's compare failed (the sort is wrong) and the interrupt was lost
        assert "Exception ignored on calling ctypes callback function" in done.stderr, done.stderr
        assert "requested None" in done.stdout and done.returncode == 0, done.stdout + done.stderr
        return
    assert "sorted [1, 2, 3, 4, 5]" in done.stdout, done.stdout + done.stderr
    assert "requested <string>:" in done.stdout and "in by_value" in done.stdout, done.stdout
    assert "stopped: SIGINT at <string>" in done.stdout, done.stdout
    assert done.returncode == 0 and done.stderr == "", done.stderr


def test_a_sigint_while_torch_save_writes_leaves_a_whole_file_and_stops_the_job_after_it():
    """SIGINT while ``torch.save`` writes a checkpoint: the handler raises nothing inside torch's C++ writer
    (a KeyboardInterrupt raised there came out as RuntimeError "[enforce fail at inline_container.cc]"),
    the file is whole, and the job stops at its next safe point. In this process, with the handler put back."""
    import io
    import signal

    class SignalledWrite(io.BytesIO):  # the signal comes while torch's C++ writes the third record
        writes = 0

        def write(self, data):
            self.writes += 1
            if self.writes == 3:
                os.kill(os.getpid(), signal.SIGINT)
                for _ in range(1000):  # Python runs the handler at a loop's jump: here, inside torch's call
                    pass
            return super().write(data)

    previous = signal.getsignal(signal.SIGINT)
    worker_sigint.install(forget=True)
    try:
        buf = SignalledWrite()
        with worker_sigint.running():
            torch.save({"x": torch.arange(100_000)}, buf)
            assert "in write" in worker_sigint.requested()
            with pytest.raises(KeyboardInterrupt, match="SIGINT at"):
                worker_sigint.safe_point()
        assert torch.equal(torch.load(io.BytesIO(buf.getvalue()))["x"], torch.arange(100_000))
        worker_sigint.install(forget=True)  # no SIGINT since: a safe point passes
        with worker_sigint.running():
            worker_sigint.safe_point()
    finally:
        worker_sigint.install(forget=True)  # this test's SIGINT is forgotten, then pytest's handler is back
        signal.signal(signal.SIGINT, previous)


def test_reinterrupt_is_due_after_the_grace_then_again_every_interval(monkeypatch):
    """A command interrupts its running jobs ``INTERRUPT_GRACE_S`` after Ctrl-C, then every
    ``INTERRUPT_AGAIN_S`` while any still runs (the study's and ``bresa train``'s one schedule)."""
    from bresa_agent.training import jobs

    now = [100.0]
    monkeypatch.setattr(jobs.time, "monotonic", lambda: now[0])
    clock = jobs.Reinterrupt()
    ctrl_c_at = 100.0
    due = []
    for t in [100.5, 101.9, 102.1, 102.2, 111.0, 112.2, 112.3, 122.4]:
        now[0] = t
        due.append(clock.due(ctrl_c_at))
    assert due == [False, False, True, False, False, True, False, True]
    assert clock.times == 3
