"""The reference of one action (Sec. III-D): linear interpolation from the position at the start of the
action to its target, at constant speed, sampled at the control ticks. numpy, and one compiled (numba)
function of the reference, which the impedance law's tick calls too; no ROS."""

from __future__ import annotations

import math
import operator

import numba as nb
import numpy as np

from bresa_core.small_linalg import JIT

START, DIRECTION, TARGET, VELOCITY, STEP, LENGTH, TICKS = 0, 3, 6, 9, 12, 13, 14
"""Offsets into ``LinearTrajectory.params`` (float64, 15): start, u, target, the velocity u speed (3 each),
then the step per tick, L and the tick count."""


@nb.njit(**JIT)
def reference_at(params, k, position, velocity) -> None:
    """``LinearTrajectory.reference_into`` of the trajectory whose ``params`` these are: position (3,) and
    velocity (3,) at tick ``k`` >= 0 (``arc_length``'s arithmetic, so the same numbers bit for bit)."""
    step, length = params[STEP], params[LENGTH]
    arc = length if k >= params[TICKS] else k * step
    if arc >= length:
        for i in range(3):
            position[i] = params[TARGET + i]
            velocity[i] = 0.0
    else:
        s = k * step
        for i in range(3):
            position[i] = params[DIRECTION + i] * s + params[START + i]
            velocity[i] = params[VELOCITY + i]


_ZERO_LENGTH = 1e-12
"""A path shorter than this (m) is no motion: the reference is the target from tick 0."""


def _point(name: str, value) -> np.ndarray:
    array = np.array(value, dtype=float)
    if array.shape != (3,) or not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be 3 finite numbers, got {value!r}")
    array.flags.writeable = False
    return array


def _positive(name: str, value) -> float:
    number = float(value)
    if not (math.isfinite(number) and number > 0.0):
        raise ValueError(f"{name} must be finite and > 0, got {value!r}")
    return number


class LinearTrajectory:
    """p_ref(k) = start + u min(k speed dt, L), L = ||target - start||, u = (target - start) / L.

    Positions in the frame of ``start`` and ``target`` (the world frame for the impedance law), metres.
    """

    def __init__(self, start, target, speed: float, dt: float = 0.001) -> None:
        self.start = _point("start", start)
        """(3,) the position at the start of the action."""
        self.target = _point("target", target)
        """(3,) the target of the action."""
        self.speed, self.dt = _positive("speed", speed), _positive("dt", dt)
        """Speed of the reference (m/s) and control period (s)."""
        delta = self.target - self.start
        self.length = float(np.linalg.norm(delta))
        """L (m), the length of the path."""
        moving = self.length >= _ZERO_LENGTH
        self.direction = delta / self.length if moving else np.zeros(3)
        """u (3,), the unit direction of motion (zero for no motion)."""
        self.direction.flags.writeable = False
        self.step = self.speed * self.dt
        """Path covered per tick (m)."""
        # ticks to reach the target; the 1e-9 keeps an exact multiple of the step from rounding up
        self.ticks = max(0, math.ceil(self.length / self.step - 1e-9)) if moving else 0
        """The first tick at which the reference is the target."""
        self._velocity = self.direction * self.speed
        self._velocity.flags.writeable = False
        self.target_xyz = tuple(self.target.tolist())
        """The target as three floats (``math.dist`` of two float sequences is faster than of arrays)."""
        self.params = np.concatenate(
            [self.start, self.direction, self.target, self._velocity, [self.step, self.length, float(self.ticks)]]
        )
        """The trajectory as the compiled tick reads it (``reference_at``; offsets ``START``..``TICKS``)."""
        self.params.flags.writeable = False

    def arc_length(self, k: int) -> float:
        """Path length (m) of the reference at tick ``k`` >= 0, in [0, L]."""
        k = operator.index(k)
        if k < 0:
            raise ValueError(f"tick must be >= 0, got {k}")
        return self.length if k >= self.ticks else k * self.step

    def reference(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """(position (3,), velocity (3,)) of the reference at tick ``k``; from tick ``ticks`` on, the target
        and zero velocity."""
        position, velocity = np.empty(3), np.empty(3)
        self.reference_into(k, position, velocity)
        return position, velocity

    def reference_into(self, k: int, position: np.ndarray, velocity: np.ndarray) -> None:
        """``reference(k)`` written into ``position`` (3,) and ``velocity`` (3,): the 1 kHz path, without
        the new arrays (the same values, bit for bit)."""
        k = operator.index(k)
        if k < 0:
            raise ValueError(f"tick must be >= 0, got {k}")
        reference_at(self.params, k, position, velocity)

    def segment(self, k: int, length: float) -> np.ndarray:
        """(3,) the reference displacement over the next ``length`` metres of path from tick ``k``: shorter
        where the path ends, zero after."""
        if not (math.isfinite(length) and length >= 0.0):
            raise ValueError(f"length must be finite and >= 0, got {length!r}")
        s0 = self.arc_length(k)
        return self.direction * (min(s0 + length, self.length) - s0)
