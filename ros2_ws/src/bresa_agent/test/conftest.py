"""Small, fast versions of the nav run for tests (the real components, smaller sizes)."""

import dataclasses

import pytest

from bresa_agent.config import load_run_config

from agent_test_helpers import SMALL


@pytest.fixture
def small_run():
    def make(method="bresa", episodes=3, extra=()):
        return load_run_config("nav", method, overrides=[*SMALL, *extra], episodes=episodes)

    return make


@pytest.fixture
def replace():
    return dataclasses.replace
