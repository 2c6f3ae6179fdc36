"""bresa_controller.tick_request in MuJoCo: a tare alone, a homing then its tare, and a homing that fails
(no tare after it), ticked as the controller node ticks them."""

import numpy as np
import pytest

from bresa_controller.homing import HomingConfig
from bresa_controller.tick_request import TickRequest
from bresa_sim.maze import MazeConfig, MazeEnv


@pytest.fixture(scope="module")
def env():
    return MazeEnv(MazeConfig(randomize_spheres=False))


def _run(env, call: TickRequest, bias=np.zeros(6), max_ticks=60_000):
    """Tick ``call`` on the env's physics with a reading of the sensor (plus ``bias``) each tick."""
    ctl = env.controller
    for _ in range(max_ticks):
        raw = env.physics.ft_wrench() + bias
        tau = call.step(ctl, raw, fresh_reading=True)
        if call.outcome is not None:
            return call.outcome
        env.physics.step(tau)
        ctl.observe(env.physics.q, env.physics.dq, raw - bias)
    raise AssertionError("the request did not end")


def _settled(env):
    env.reset(seed=0)
    env.step(np.array([0.0, 0.0, 800.0, 800.0]))


def test_a_tare_alone_measures_the_sensors_offset(env):
    _settled(env)
    offset = np.array([1.5, -2.0, 9.0, 0.1, -0.05, 0.02])  # a real sensor's bias and the peg's weight
    call = TickRequest("tare", tare_samples=50, tare_max_spread=2.0)
    success, message = _run(env, call, bias=offset)
    assert success, message
    np.testing.assert_allclose(call.bias, offset, atol=0.2)  # the sim's own reading at rest is near zero
    assert "over 50 readings" in message and call.homing is None


def test_a_homing_then_its_tare(env):
    env.reset(seed=0, options={"start": env.layout.point_at(0.3)})
    env.step(np.array([0.0, 0.0, 800.0, 800.0]))
    start = (*env.layout.start, env.tip_z)
    config = HomingConfig(start=start, clearance_z=env.layout.floor_z + env.layout.wall_height + 0.02)
    call = TickRequest("homing", 20, 2.0, config, tare_after=True)
    success, message = _run(env, call)
    assert success, message
    assert np.linalg.norm(env.controller.state[:3] - np.array(start)) < config.tolerance
    said = message.split("; ")
    assert len(said) == 2 and "over 20 readings" in said[1] and call.bias is not None


def test_a_failed_homing_answers_without_a_tare(env):
    env.reset(seed=0, options={"start": env.layout.point_at(0.3)})
    start = (*env.layout.start, env.tip_z)
    config = HomingConfig(start=start, clearance_z=env.layout.floor_z + env.layout.wall_height + 0.02, timeout=0.05)
    call = TickRequest("homing", 20, 2.0, config, tare_after=True)
    success, message = _run(env, call)
    assert not success and "0.05" in message and call.tare is None and call.bias is None
    assert call.step(env.controller, np.zeros(6), True) is not None  # a step after the end holds


def test_bad_requests_are_refused():
    with pytest.raises(ValueError, match="kind"):
        TickRequest("dance", 10, 2.0)
    with pytest.raises(ValueError, match="HomingConfig"):
        TickRequest("homing", 10, 2.0)
    with pytest.raises(ValueError, match="at least one sample"):
        TickRequest("tare", 0, 2.0)
