"""Small, fast versions of the nav run for tests (the real components, smaller sizes)."""
import dataclasses
import time

import pytest

from bresa_agent.config import load_run_config

SMALL = ["offline.n_tuples=600", "agent.pretrain_steps=20", "agent.batch_size=32", "agent.hidden=[32, 32]",
         "agent.learning_starts=16", "agent.buffer_size=20000", "env.horizon=30"]


@pytest.fixture
def small_run():
    def make(method="bresa", episodes=3, extra=()):
        return load_run_config("nav", method, overrides=[*SMALL, *extra], episodes=episodes)

    return make


@pytest.fixture
def replace():
    return dataclasses.replace


def wait_until(predicate, timeout, what):
    """Poll ``predicate`` until true; AssertionError naming ``what`` after ``timeout`` seconds."""
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.02)
