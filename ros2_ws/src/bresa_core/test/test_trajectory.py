"""The linear reference of one action (Sec. III-D)."""

import numpy as np
import pytest

from bresa_core.trajectory import LinearTrajectory


def test_reference_reaches_the_target_at_ticks_at_constant_speed():
    start, target = np.array([0.3, -0.1, 0.5]), np.array([0.34, -0.07, 0.5])  # 5 cm
    path = LinearTrajectory(start, target, speed=0.03, dt=0.001)
    assert path.length == pytest.approx(0.05)
    assert path.ticks == 1667  # ceil(0.05 / 3e-5)
    positions = np.array([path.reference(k)[0] for k in range(path.ticks + 5)])
    np.testing.assert_allclose(positions[0], start)
    np.testing.assert_allclose(positions[path.ticks :], np.tile(target, (5, 1)))
    assert np.linalg.norm(positions[path.ticks - 1] - target) > 0.0
    steps = np.linalg.norm(np.diff(positions[: path.ticks], axis=0), axis=1)
    np.testing.assert_allclose(steps, 0.03 * 0.001, rtol=1e-9)  # constant speed
    assert 0.0 < np.linalg.norm(positions[path.ticks] - positions[path.ticks - 1]) <= 3e-5 + 1e-15
    u = (target - start) / 0.05
    np.testing.assert_allclose(np.cross(positions - start, u), 0.0, atol=1e-15)  # on the line
    np.testing.assert_allclose(path.reference(path.ticks - 1)[1], 0.03 * u)
    np.testing.assert_allclose(path.reference(path.ticks)[1], 0.0)
    np.testing.assert_allclose(path.reference(10**6)[1], 0.0)


def test_an_exact_multiple_of_the_step_does_not_round_up():
    path = LinearTrajectory([0.0, 0.0, 0.0], [0.1, 0.0, 0.0], speed=0.1, dt=0.001)
    assert path.ticks == 1000
    np.testing.assert_allclose(path.reference(999)[0], [0.0999, 0.0, 0.0])


def test_segment_is_the_reference_displacement_over_the_next_metres():
    path = LinearTrajectory([0.0, 0.0, 0.0], [0.0, 0.06, 0.08], speed=0.05, dt=0.001)  # 10 cm
    u = np.array([0.0, 0.6, 0.8])
    np.testing.assert_allclose(path.segment(0, 0.02), 0.02 * u)
    np.testing.assert_allclose(path.segment(1000, 0.02), 0.02 * u)  # at 5 cm
    np.testing.assert_allclose(path.segment(1800, 0.02), 0.01 * u)  # at 9 cm: 1 cm left
    np.testing.assert_allclose(path.segment(path.ticks, 0.02), 0.0)
    np.testing.assert_allclose(path.segment(5000, 0.02), 0.0)
    np.testing.assert_allclose(path.segment(0, 0.0), 0.0)
    np.testing.assert_allclose(path.segment(0, 1.0), [0.0, 0.06, 0.08])


def test_no_motion_is_the_target_from_the_first_tick():
    path = LinearTrajectory([0.1, 0.2, 0.3], [0.1, 0.2, 0.3], speed=0.05)
    assert path.ticks == 0 and path.length == 0.0
    position, velocity = path.reference(0)
    np.testing.assert_allclose(position, [0.1, 0.2, 0.3])
    np.testing.assert_allclose(velocity, 0.0)
    np.testing.assert_allclose(path.segment(0, 0.01), 0.0)


def test_returned_arrays_are_the_callers():
    path = LinearTrajectory([0.0, 0.0, 0.0], [0.01, 0.0, 0.0], speed=0.05)
    position, velocity = path.reference(path.ticks)
    position[:] = 9.0
    velocity[:] = 9.0
    np.testing.assert_allclose(path.reference(path.ticks)[0], [0.01, 0.0, 0.0])
    np.testing.assert_allclose(path.reference(0)[1], [0.05, 0.0, 0.0])


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"speed": 0.0}, "speed"),
        ({"speed": -0.1}, "speed"),
        ({"speed": float("nan")}, "speed"),
        ({"dt": 0.0}, "dt"),
        ({"dt": float("inf")}, "dt"),
        ({"start": [0.0, np.nan, 0.0]}, "start"),
        ({"target": [0.0, 0.0]}, "target"),
    ],
)
def test_validation(kwargs, field):
    args = {"start": [0.0, 0.0, 0.0], "target": [0.1, 0.0, 0.0], "speed": 0.05, "dt": 0.001, **kwargs}
    with pytest.raises(ValueError, match=field):
        LinearTrajectory(**args)


def test_ticks_and_lengths_are_checked():
    path = LinearTrajectory([0.0, 0.0, 0.0], [0.1, 0.0, 0.0], speed=0.05)
    with pytest.raises(ValueError, match="tick"):
        path.reference(-1)
    with pytest.raises(ValueError, match="length"):
        path.segment(0, -0.01)
    with pytest.raises(TypeError):
        path.reference(1.5)


def test_reference_into_writes_the_reference_into_the_callers_arrays():
    path = LinearTrajectory([0.31, -0.12, 0.5], [0.337, -0.101, 0.5], speed=0.1)
    position, velocity = np.full(3, np.nan), np.full(3, np.nan)
    for k in (0, 1, 7, path.ticks - 1, path.ticks, path.ticks + 3):
        path.reference_into(k, position, velocity)
        expected = path.target if k >= path.ticks else path.start + path.direction * (k * path.step)
        assert position.tolist() == expected.tolist()  # bit for bit: the 1 kHz path changes no result
        assert velocity.tolist() == (path.direction * path.speed if k < path.ticks else np.zeros(3)).tolist()
