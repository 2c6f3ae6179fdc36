"""The torque guard's deadline logic (``bresa_controller.torque_guard``), on a clock of the test's."""

import pytest

from bresa_controller.torque_guard import GuardConfig, StaleTorqueGuard


def test_zero_once_the_newest_command_is_older_than_the_deadline_then_every_repeat():
    guard = StaleTorqueGuard(GuardConfig(deadline=0.005, repeat=0.1))
    assert not guard.zero_due(10.0) and guard.wait(10.0) == 0.1  # nothing sent yet: nothing to guard
    assert not guard.command(1.0)
    assert guard.wait(1.002) == pytest.approx(0.003)
    assert not guard.zero_due(1.0049)
    assert guard.zero_due(1.0051) and guard.trips == 1
    assert not guard.zero_due(1.006)  # sent: the next after ``repeat``
    assert guard.wait(1.006) == pytest.approx(0.0991)
    assert guard.zero_due(1.1052) and guard.trips == 1  # the same silence
    assert guard.command(1.2)  # the silence ends
    assert not guard.zero_due(1.2049) and guard.zero_due(1.2051) and guard.trips == 2


def test_commands_that_keep_coming_never_trip_it():
    guard = StaleTorqueGuard(GuardConfig())
    for k in range(10_000):
        guard.command(k * 0.001)
        assert not guard.zero_due(k * 0.001 + 0.0049)
    assert guard.trips == 0


@pytest.mark.parametrize(
    "deadline, repeat, why",
    [
        (0.0, 0.1, "deadline must be in (0, 1] s"),
        (2.0, 2.0, "deadline must be in (0, 1] s"),
        (0.005, 0.001, "repeat must be in [deadline, 10] s"),
        (float("nan"), 0.1, "deadline"),
        (5, 0.1, "deadline"),
    ],
)
def test_bad_times_are_refused(deadline, repeat, why):
    with pytest.raises(ValueError, match=why.replace("(", r"\(").replace(")", r"\)").replace("[", r"\[")):
        GuardConfig(deadline, repeat)


def test_a_torque_beyond_its_joints_limit_is_named_and_one_within_is_not():
    import numpy as np

    from bresa_controller.torque_guard import beyond_limits
    from bresa_core.robot_model import TORQUE_LIMITS

    assert beyond_limits(TORQUE_LIMITS.copy()) is None and beyond_limits(-TORQUE_LIMITS) is None  # at the limit
    over = np.zeros(7)
    over[4] = -12.5
    assert beyond_limits(over) == "joint 5 torque -12.5 Nm beyond its limit 12 Nm"
    assert beyond_limits(np.full(7, 1e308)) == "joint 1 torque 1e+308 Nm beyond its limit 87 Nm"
