"""SIGINT in a worker process (``bresa_agent.worker_sigint``), with real spawn workers and the real trainer:
a SIGINT that no KeyboardInterrupt carried stops a training job at its next episode's end with a
checkpoint, and an idle worker's SIGINT prints nothing and stops the next job before it starts."""
import csv
import multiprocessing as mp
import os
import time
from concurrent.futures import ProcessPoolExecutor

import pytest
import torch

from bresa_agent import worker_sigint
from bresa_agent.jobs import Interrupted, Job, interrupt_children, run_job
from bresa_agent.trainer import train_seed

from agent_test_helpers import wait_until


def _rows(path):
    if not path.is_file():
        return []
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_a_sigint_that_raised_nothing_stops_training_at_the_episode_end_with_a_checkpoint(tmp_path, small_run, capfd):
    """``train_seed`` in a worker with the handler installed but outside ``running()``: the SIGINT is only
    remembered, as when a library drops its KeyboardInterrupt. The seed stops after the episode it was in,
    with a checkpoint of exactly the episodes in its ``episodes.csv`` (none is written otherwise here)."""
    run = small_run(episodes=400, extra=["checkpoint_every=1000"])
    seed_dir = tmp_path / "seed_0"
    with ProcessPoolExecutor(max_workers=1, mp_context=mp.get_context("spawn"), initializer=worker_sigint.install) as pool:
        future = pool.submit(train_seed, run, 0, seed_dir)
        wait_until(lambda: len(_rows(seed_dir / "episodes.csv")) >= 2 or future.done(), 120, "two episodes")
        interrupt_children()
        assert isinstance(future.exception(timeout=60), KeyboardInterrupt)
    rows = _rows(seed_dir / "episodes.csv")
    kept = torch.load(seed_dir / "checkpoint.pt", weights_only=False)["rows"]
    assert 2 <= len(kept) < 400 and [r["episode"] for r in kept] == [int(r["episode"]) for r in rows]
    err = capfd.readouterr().err
    assert f"seed 0 after episode {len(kept)} (checkpoint written) stops now" in err, err
    assert "did not stop the job" in err and "Traceback" not in err, err


def test_an_idle_worker_says_nothing_and_starts_no_job_after_a_sigint(small_run, capfd):
    """SIGINT reaches every pool worker, idle ones too: an idle worker prints no traceback and stays in the
    pool, and a job handed to it afterwards stops before it starts (``Interrupted``), so that the study's
    Ctrl-C stops it like the running ones."""
    with ProcessPoolExecutor(max_workers=2, mp_context=mp.get_context("spawn"), initializer=worker_sigint.install) as pool:
        pids = {pool.submit(os.getpid).result(timeout=60) for _ in range(4)}
        interrupt_children()
        time.sleep(0.5)
        assert pool.submit(os.getpid).result(timeout=30) in pids  # still in the pool: no worker died
        with pytest.raises(Interrupted, match="interrupted before it started"):
            pool.submit(run_job, Job("train", "s", "bresa", 0, small_run(), "/nonexistent")).result(timeout=30)
    assert "Traceback" not in capfd.readouterr().err



def test_an_interrupt_that_comes_out_of_torch_save_as_another_error_is_an_interrupt():
    """SIGINT while ``torch.save`` writes a checkpoint: torch's C++ turns the KeyboardInterrupt raised in
    its writer into a RuntimeError; inside ``running()`` it is a KeyboardInterrupt again (the study then
    records the job as interrupted, not as failed). In this process, with the handler put back after."""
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
        with pytest.raises(KeyboardInterrupt, match="surfaced as RuntimeError") as caught:
            with worker_sigint.running():
                torch.save({"x": torch.zeros(100_000)}, SignalledWrite())
        assert isinstance(caught.value.__cause__, RuntimeError)
        worker_sigint.install(forget=True)  # no SIGINT since: an error stays itself
        with pytest.raises(ValueError):
            with worker_sigint.running():
                raise ValueError("a real failure")
    finally:
        worker_sigint.install(forget=True)  # this test's SIGINT is forgotten, then pytest's handler is back
        signal.signal(signal.SIGINT, previous)


def test_reinterrupt_is_due_after_the_grace_then_again_every_interval(monkeypatch):
    """A command interrupts its running jobs ``INTERRUPT_GRACE_S`` after Ctrl-C, then every
    ``INTERRUPT_AGAIN_S`` while any still runs (the study's and ``bresa train``'s one schedule)."""
    from bresa_agent import jobs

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
