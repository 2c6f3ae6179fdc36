"""The plant hooks (``control_loop.Plant``) for a robot behind topics: the controller node's plant.

In one process the env's ``execute_action`` steps MuJoCo and sees the result at once. On a robot the
state arrives one tick later: each joint-state message is one control-loop step, ``execute_action``
computes the torque of the minor action and hands it to ``publish``, and the constraint and success are
those of the state just measured (the F/T force of this tick, the tip position of this tick).
"""

from __future__ import annotations

import math
from typing import Callable, Iterator

import numpy as np

from bresa_core.control_loop import MinorResult
from bresa_core.trajectory_controller import TrajectoryController


class RobotPlant:
    """Plant over a ``TrajectoryController`` whose state is set by ``observe`` on each message."""

    def __init__(
        self,
        controller: TrajectoryController,
        publish: Callable[[np.ndarray], None],
        force_limit: float,
        a_max: float,
        goal: tuple[float, float, float] | None = None,
    ):
        self.controller, self.publish = controller, publish
        self.force_limit, self.a_max, self.goal = force_limit, a_max, goal

    def state(self) -> np.ndarray:
        return self.controller.state

    def position(self) -> np.ndarray:
        return self.controller.position

    def intermediate_action(self, action: np.ndarray) -> Iterator[np.ndarray]:
        return self.controller.minor_actions(action)

    def execute_action(self, minor_action: np.ndarray) -> MinorResult:
        """Command this tick's torque; the constraint (contact force) and success of the measured state."""
        self.publish(self.controller.command())
        s = self.controller.state  # |F| by math.hypot: np.linalg.norm's overhead adds up at 1 kHz
        cost = math.hypot(s[6], s[7], s[8]) > self.force_limit
        success = self.goal is not None and float(np.hypot(s[0] - self.goal[0], s[1] - self.goal[1])) <= self.goal[2]
        return MinorResult.of(cost, success)

    def executed_action(self, action: np.ndarray, start_position: np.ndarray) -> np.ndarray:
        return self.controller.executed_action(action, start_position, self.a_max)
