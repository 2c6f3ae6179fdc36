"""Taring the F/T sensor: the mean wrench over a still moment, to subtract from every later reading.

The sim's sensor reads the external wrench on the tool, its own weight removed, as a tared sensor does
(``bresa_sim.maze.physics``), and Q_risk is trained on that. A real sensor reads an offset besides (its
bias, which drifts, and the peg's weight): taring it with the peg in free space at the start makes its
reading the sim's. The orientation of the peg is fixed in this task, so the weight's share is constant.
Pure numpy, no ROS: the controller node feeds one reading per tick.
"""

from __future__ import annotations

import numpy as np


class WrenchTare:
    """The mean of ``samples`` wrench readings (6,), refused when the force in them spread by more than
    ``max_spread`` N (the arm moved or touched something while taring)."""

    def __init__(self, samples: int, max_spread: float = 2.0):
        if samples < 1:
            raise ValueError(f"a tare needs at least one sample, got {samples}")
        if not max_spread > 0:
            raise ValueError(f"max_spread must be > 0 N, got {max_spread}")
        self.samples, self.max_spread = int(samples), float(max_spread)
        self._readings: list[np.ndarray] = []

    def add(self, wrench: np.ndarray) -> bool:
        """One reading (sensor frame, as it arrives); True once there are enough."""
        self._readings.append(np.array(wrench, dtype=np.float64))
        return len(self._readings) >= self.samples

    def result(self) -> tuple[np.ndarray | None, str]:
        """(bias (6,), description), or (None, why not) when the force spread too much."""
        readings = np.array(self._readings)
        force = readings[:, :3]
        spread = float(np.max(np.linalg.norm(force - force.mean(axis=0), axis=1)))
        if spread > self.max_spread:
            return None, (
                f"the force varied by up to {spread:.2f} N over the {len(readings)} readings "
                f"(> {self.max_spread:g} N): not still, or in contact"
            )
        bias = readings.mean(axis=0)
        return bias, (
            f"F/T bias force [{bias[0]:.2f}, {bias[1]:.2f}, {bias[2]:.2f}] N, torque "
            f"[{bias[3]:.3f}, {bias[4]:.3f}, {bias[5]:.3f}] Nm over {len(readings)} readings"
        )
