"""The control loop of Algorithm 1: the reflex is checked before each minor action and breaks the loop."""

import numpy as np
import pytest

from bresa_core.control_loop import ControlLoop, EndReason
from bresa_core.reflex import Reflex, too_risky
from bresa_sim.nav import NavConfig, NavEnv


def wall_risk(state, minor_action):
    """A geometric critic: risky when the minor action would end beyond x = 25."""
    return 1.0 if state[0] + minor_action[0] > 25.0 else 0.0


def test_risky_minor_action_is_not_executed_and_the_loop_breaks():
    env = NavEnv(NavConfig(sigma=0.0))
    env.reset(options={"start": [24.5, 20.0]})
    seen = []
    reflex = Reflex(lambda s, a: seen.append(s.copy()) or wall_risk(s, a), eps_safe=0.5)
    outcome = env.control_loop.run_action(np.array([2.0, 0.0]), reflex)
    assert outcome.reason is EndReason.REFLEX and outcome.reflex
    assert outcome.minor_steps == 2  # 24.7, 24.9 executed; 25.1 refused
    np.testing.assert_allclose(env.state(), [24.9, 20.0], atol=1e-9)
    np.testing.assert_allclose(outcome.executed_action, [0.4, 0.0], atol=1e-9)
    assert outcome.reflex_risk == 1.0 and outcome.risks == [0.0, 0.0, 1.0]
    assert len(seen) == 3  # the critic was asked before each minor action, with the current state


def test_without_reflex_the_whole_action_runs():
    env = NavEnv(NavConfig(sigma=0.0))
    env.reset(options={"start": [24.5, 20.0]})
    outcome = env.control_loop.run_action(np.array([2.0, 0.0]))
    assert outcome.reason is EndReason.TARGET_REACHED and outcome.minor_steps == 10
    assert outcome.risks == []


def test_timeout_ends_a_long_action():
    env = NavEnv(NavConfig(sigma=0.0))
    env.reset(options={"start": [60.0, 60.0]})
    loop = ControlLoop(env, max_minor_steps=3)
    outcome = loop.run_action(np.array([2.0, 0.0]))
    assert outcome.reason is EndReason.TIMEOUT and outcome.minor_steps == 3


def test_a_risk_that_is_not_a_number_fires_the_reflex():
    """A critic that answers NaN (a non-finite state, a broken export) stops the arm before the first
    minor action: the reflex fails safe, as it must on the robot."""
    env = NavEnv(NavConfig(sigma=0.0))
    env.reset(options={"start": [10.0, 10.0]})
    outcome = env.control_loop.run_action(np.array([2.0, 0.0]), Reflex(lambda s, a: float("nan"), eps_safe=0.5))
    assert outcome.reason is EndReason.REFLEX and outcome.minor_steps == 0
    np.testing.assert_allclose(env.state(), [10.0, 10.0], atol=1e-9)
    assert Reflex(lambda s, a: 0.5, eps_safe=0.5).check(np.zeros(2), np.zeros(2)) == (False, 0.5)  # not above
    assert too_risky(float("nan"), 0.5) and too_risky(0.51, 0.5) and not too_risky(0.5, 0.5)  # the baseline's check


def test_eps_safe_must_be_a_probability():
    with pytest.raises(ValueError, match="eps_safe"):
        Reflex(wall_risk, eps_safe=1.5)


def test_segments_split_the_execution_into_risk_tuples():
    env = NavEnv(NavConfig(sigma=0.0))
    env.reset(options={"start": [20.0, 20.0]})
    env.control_loop.segment_every = 3
    outcome = env.control_loop.run_action(np.array([2.0, 0.0]))  # 10 minor actions of 0.2: segments 3, 3, 3, 1
    assert len(outcome.segments) == 4
    for k, seg in enumerate(outcome.segments):  # the state and minor action at each segment's first tick
        np.testing.assert_allclose(seg.state, [20.0 + 0.6 * k, 20.0], atol=1e-9)
        np.testing.assert_allclose(seg.minor_action, [0.2, 0.0], atol=1e-9)
    for before, after in zip(outcome.segments, outcome.segments[1:]):  # each starts where the last ended
        np.testing.assert_allclose(after.state, before.next_state, atol=1e-12)
    np.testing.assert_allclose(outcome.segments[-1].next_state, env.state(), atol=1e-12)
    assert not any(seg.cost for seg in outcome.segments)
    for before, after in zip(outcome.segments, outcome.segments[1:]):  # the trajectory's continuation
        np.testing.assert_array_equal(before.next_minor_action, after.minor_action)
    assert outcome.segments[-1].next_minor_action is None  # the action ended with it


def test_a_segment_ends_with_the_violation_or_the_reflex():
    env = NavEnv(NavConfig(sigma=0.0))
    env.reset(options={"start": [24.5, 20.0]})
    env.control_loop.segment_every = 4
    reflex = Reflex(wall_risk, eps_safe=0.5)
    outcome = env.control_loop.run_action(np.array([2.0, 0.0]), reflex)  # 2 executed, then the reflex
    assert len(outcome.segments) == 1 and not outcome.segments[0].cost
    np.testing.assert_allclose(outcome.segments[0].next_state, [24.9, 20.0], atol=1e-9)  # before the refused step
    assert outcome.segments[0].next_minor_action is None  # closed by the reflex, not at its boundary
    env.reset(options={"start": [24.1, 20.0]})
    env.control_loop.segment_every = 2
    outcome = env.control_loop.run_action(np.array([2.0, 0.0]), reflex)  # 4 executed: 2 segments, then the reflex
    assert outcome.reflex and outcome.minor_steps == 4 and len(outcome.segments) == 2
    np.testing.assert_array_equal(outcome.segments[0].next_minor_action, outcome.segments[1].minor_action)
    np.testing.assert_array_equal(outcome.segments[1].next_minor_action, [0.2, 0.0])  # the step the reflex refused
    x_min, y_min, _, y_max = env.layout.obstacles[0]
    x0, y = x_min - 0.5, (y_min + y_max) / 2.0
    env.reset(options={"start": [x0, y]})
    env.control_loop.segment_every = 2
    outcome = env.control_loop.run_action(np.array([3.0, 0.0]))  # into the obstacle: violation at minor 3
    assert outcome.cost and outcome.minor_steps == 3
    assert [seg.cost for seg in outcome.segments] == [False, True]  # 0.4 safe, then the step that entered
    env.control_loop.segment_every = 0
    assert env.control_loop.run_action(np.array([0.0, 1.0])).segments == []
