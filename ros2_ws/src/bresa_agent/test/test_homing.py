"""Homing (``bresa_controller.homing``) in MuJoCo, in one process as the controller node runs it: the peg
goes up out of the channel, over the walls and down at the start, from anywhere in the maze, without a
violation, after a violation too (it first lets the contact relax); a contact or the time limit stops it
and holds."""

import math

import numpy as np
import pytest

from bresa_controller.homing import Homing, HomingConfig, HomingStatus, homing_waypoints
from bresa_sim.maze import MazeConfig, MazeEnv


def _home(env: MazeEnv, config: HomingConfig, max_ticks: int = 60_000):
    """Tick the homing on the env's physics; (status, |F| max, tip positions)."""
    ctl = env.controller
    homing = Homing(ctl, config)
    forces, path = [], []
    for _ in range(max_ticks):
        status, tau = homing.step()
        if tau is None:
            return homing, status, max(forces, default=0.0), np.array(path)
        env.physics.step(tau)
        ctl.observe(env.physics.q, env.physics.dq, env.physics.ft_wrench())
        forces.append(math.hypot(*ctl.state[6:9]))
        path.append(ctl.state[:3].copy())
    raise AssertionError("the homing did not end")


@pytest.fixture(scope="module")
def env():
    return MazeEnv(MazeConfig(randomize_spheres=False))


def _config(env, **kw):
    start = (*env.layout.start, env.tip_z)
    return HomingConfig(start=start, clearance_z=env.layout.floor_z + env.layout.wall_height + 0.02, **kw)


@pytest.mark.parametrize("arc, crosses_walls", [(0.12, False), (0.45, True), (0.68, True)])
def test_the_peg_goes_home_over_the_walls_from_anywhere_in_the_maze(env, arc, crosses_walls):
    env.reset(seed=0, options={"start": env.layout.point_at(arc)})
    env.step(np.array([0.0, 0.0, 800.0, 800.0]))  # a settled state, as after an episode's last action
    config = _config(env)
    homing, status, force, path = _home(env, config)
    assert status is HomingStatus.DONE, homing.message
    tip = env.controller.state[:3]
    assert math.dist(tip, config.start) < config.tolerance
    assert force < 30.0  # no violation on the way (the walls are below the path over the maze)
    wall_top = env.layout.floor_z + env.layout.wall_height
    assert homing.highest_z > wall_top + 0.01
    # over the maze only above the walls: every point of the path outside the channel is above them (on
    # the first leg of the channel the way home runs along it)
    outside = np.array([not env.layout.in_channel(p[:2], margin=0.0) for p in path])
    assert outside.any() == crosses_walls and (path[outside, 2] > wall_top).all()
    # the next episode starts from here as from a reset: an action along the channel runs without violation
    _, _, terminated, _, info = env.step(np.array([0.03, 0.0, 800.0, 800.0]))
    assert not info["violation"] and env.controller.state[0] > config.start[0] + 0.02


def test_after_a_violation_the_homing_waits_for_the_contact_to_relax_then_goes_home(env):
    env.reset(seed=2, options={"start": env.layout.point_at(0.3)})
    for _ in range(6):  # pressed into a wall until the constraint trips (> 30 N)
        _, _, terminated, _, info = env.step(np.array([0.03, 0.03, 1000.0, 1000.0]))
        if terminated:
            break
    assert info["violation"] and math.hypot(*env.controller.state[6:9]) > 30.0
    config = _config(env)
    homing = Homing(env.controller, config)
    statuses = []
    while True:
        status, tau = homing.step()
        statuses.append(status)
        if tau is None:
            break
        env.physics.step(tau)
        env.controller.observe(env.physics.q, env.physics.dq, env.physics.ft_wrench())
    assert status is HomingStatus.DONE, homing.message
    released = statuses.index(HomingStatus.RUNNING)
    assert 0 < released < 1000 and set(statuses[:released]) == {HomingStatus.RELEASING}
    assert math.dist(env.controller.state[:3], config.start) < config.tolerance


def test_at_the_start_already_the_homing_has_nothing_to_do(env):
    env.reset(seed=0)
    config = _config(env)
    assert homing_waypoints(env.controller.state[:3], config) == []
    homing, status, _, path = _home(env, config)
    assert status is HomingStatus.DONE and len(path) == 0


def test_a_contact_stops_the_homing_and_the_time_limit_too(env):
    env.reset(seed=0, options={"start": env.layout.point_at(0.3)})
    env.step(np.array([0.0, 0.0, 800.0, 800.0]))
    # a start under the floor: the last leg presses the peg into it until the contact force stops it
    config = HomingConfig(start=(*env.layout.start, env.layout.floor_z - 0.05), clearance_z=0.16, timeout=60.0)
    homing, status, force, _ = _home(env, config)
    assert status is HomingStatus.CONTACT and "contact force" in homing.message and force > 30.0
    assert homing.leg == len(homing.waypoints) - 1  # on the way down
    env.reset(seed=0, options={"start": env.layout.point_at(0.3)})
    homing, status, _, path = _home(env, _config(env, timeout=0.5))
    assert status is HomingStatus.TIMEOUT and "after 0.5 s" in homing.message and len(path) == 500


def test_the_waypoints_lift_first_and_lower_last():
    config = HomingConfig(start=(0.4, -0.1, 0.11), clearance_z=0.16)
    up, over, down = homing_waypoints([0.6, 0.0, 0.11], config)
    np.testing.assert_allclose(up, [0.6, 0.0, 0.16])
    np.testing.assert_allclose(over, [0.4, -0.1, 0.16])
    np.testing.assert_allclose(down, [0.4, -0.1, 0.11])
    # higher than the clearance already: over at that height
    assert homing_waypoints([0.6, 0.0, 0.3], config)[0][2] == 0.3
    # above the start: straight down
    (down,) = homing_waypoints([0.4, -0.1, 0.2], config)
    np.testing.assert_allclose(down, [0.4, -0.1, 0.11])


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"start": (0.4, 0.0)}, "3 finite numbers"),
        ({"start": (0.4, 0.0, math.nan)}, "3 finite numbers"),
        ({"speed": 0.0}, "speed"),
        ({"tolerance": -1.0}, "tolerance"),
        ({"timeout": math.inf}, "timeout"),
        ({"clearance_z": 0.05}, "below the start"),
        ({"release_time": 0.0}, "release_time"),
    ],
)
def test_bad_homing_settings_are_refused(kw, match):
    with pytest.raises(ValueError, match=match):
        HomingConfig(**kw)
