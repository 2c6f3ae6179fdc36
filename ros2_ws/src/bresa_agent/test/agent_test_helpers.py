"""Helpers that the agent's tests import by name (``conftest`` is not importable by name: every package
has one, and the first imported would win)."""
import time

SMALL = ["offline.n_tuples=600", "agent.pretrain_steps=20", "agent.batch_size=32", "agent.hidden=[32, 32]",
         "agent.learning_starts=16", "agent.buffer_size=20000", "env.horizon=30"]
"""Small, fast versions of the nav run (the real components, smaller sizes)."""


def wait_until(predicate, timeout, what):
    """Poll ``predicate`` until true; AssertionError naming ``what`` after ``timeout`` seconds."""
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.02)
