"""When the torque guard sends zero: the deadline logic of ``torque_guard_node``, pure (no rclpy).

The effort controller of ros2_control (JointGroupEffortController) writes its last command to the joints
every cycle, with no timeout: a torque outlives the controller that sent it. The guard forwards the
commands and, once the newest one is older than ``deadline``, commands zero, and again every ``repeat``
while the silence lasts (one lost zero does not leave the torque on). A command after a silence is
forwarded again: a controller back from a hang drives the arm from the state it reads then.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bresa_core.robot_model import TORQUE_LIMITS
from bresa_msgs_py.parameter_table import ParameterSpec, parameter_table
from bresa_msgs_py.realtime import thread_priority_spec

INPUT_TOPIC = "/bresa/torque_guard/commands"
OUTPUT_TOPIC = "/joint_group_effort_controller/commands"


@dataclass(frozen=True)
class GuardConfig:
    """The guard's two times."""

    deadline: float = 0.005
    """s without a command before zero is commanded: five missed 1 kHz ticks. The rest of the 10 ms from a
    fault to zero at the effort controller is the guard's wake-up and one DDS delivery on the robot's host."""
    repeat: float = 0.1
    """s between the zeros sent while the silence lasts."""

    def __post_init__(self) -> None:
        if not (isinstance(self.deadline, float) and 0.0 < self.deadline <= 1.0):
            raise ValueError(f"deadline must be in (0, 1] s, got {self.deadline!r}")
        if not (isinstance(self.repeat, float) and self.deadline <= self.repeat <= 10.0):
            raise ValueError(f"repeat must be in [deadline, 10] s, got {self.repeat!r}")


_DEFAULTS = GuardConfig()
GUARD_PARAMETERS = parameter_table(
    ParameterSpec(
        "deadline",
        _DEFAULTS.deadline,
        "Zero is commanded once the newest command is older than this (s): five missed 1 kHz ticks.",
        low=0.0,
        low_open=True,
        high=1.0,
        unit="s",
        constraints="<= repeat",
    ),
    ParameterSpec(
        "repeat",
        _DEFAULTS.repeat,
        "While the silence lasts, zero is commanded again every this long (s): one lost zero leaves no torque on.",
        low=0.0,
        low_open=True,
        high=10.0,
        unit="s",
        constraints=">= deadline",
    ),
    ParameterSpec(
        "input_topic",
        INPUT_TOPIC,
        "The controller's torque commands (the controller's topics.effort_commands on the robot).",
        constraints="a ROS topic name, not output_topic",
    ),
    ParameterSpec(
        "output_topic",
        OUTPUT_TOPIC,
        "The effort controller's command topic, where valid commands and the zeros go.",
        constraints="a ROS topic name, not input_topic",
    ),
    thread_priority_spec("the guard's thread (as the controller manager's on the robot's PC)"),
)
"""The torque guard node's parameters."""


def beyond_limits(effort: np.ndarray, limits: np.ndarray = TORQUE_LIMITS) -> str | None:
    """Why a command of 7 finite torques (Nm) must not reach the arm: a torque beyond its joint's limit, which
    no controller of this project sends (the impedance law saturates there) but a hostile or broken publisher
    on the guard's input may; None where every torque is within."""
    over = np.flatnonzero(np.abs(effort) > limits)
    if over.size == 0:
        return None
    j = int(over[0])
    return f"joint {j + 1} torque {effort[j]:.6g} Nm beyond its limit {limits[j]:g} Nm"


class StaleTorqueGuard:
    """The guard's state: ``command(now)`` for each forwarded command, ``zero_due(now)`` whether to command zero
    now, ``wait(now)`` how long to wait for the next command before asking again (times in s, one clock)."""

    def __init__(self, config: GuardConfig) -> None:
        self.config = config
        self.last_command: float | None = None
        """When the newest command came (None: none yet: nothing to guard, the effort controller has none)."""
        self.last_zero: float | None = None
        """When the guard last commanded zero in this silence (None: not silent)."""
        self.trips = 0
        """Silences so far (each began with a zero)."""

    def command(self, now: float) -> bool:
        """A command came and is forwarded; True when it ends a silence."""
        ended = self.last_zero is not None
        self.last_command, self.last_zero = now, None
        return ended

    def zero_due(self, now: float) -> bool:
        """Whether to command zero now (and count it as sent)."""
        if self.last_command is None or now - self.last_command < self.config.deadline:
            return False
        if self.last_zero is None:
            self.trips += 1
        elif now - self.last_zero < self.config.repeat:
            return False
        self.last_zero = now
        return True

    def wait(self, now: float) -> float:
        """s until the next zero could be due (>= 0); ``repeat`` when nothing is guarded yet."""
        if self.last_command is None:
            return self.config.repeat
        due = (
            self.last_command + self.config.deadline if self.last_zero is None else self.last_zero + self.config.repeat
        )
        return max(0.0, due - now)
