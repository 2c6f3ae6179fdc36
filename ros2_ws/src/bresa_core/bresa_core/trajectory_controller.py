"""The maze's trajectory controller (Sec. III-D): one high-level action (dp, K1, K2) as 1 kHz ticks of a
linear reference tracked by the Cartesian impedance law. Pure (no ROS, no MuJoCo): the training env and
the controller node both drive it, one tick per state.

Per tick: ``observe(q, dq, wrench)`` computes the kinematics and the 12-D state s_hat; ``minor_action()``
is the next a_hat (the reference's next ``minor_action_size`` of path with K1, K2, or with
``minor_action: from_tip`` the way from the tip to the reference that far ahead), or None once the
reference has arrived and the tip is within ``tolerance`` of the target; ``command()`` advances the
reference one tick and returns the saturated joint torques. ``hold()`` tracks the current pose (after
a reflex, or between actions).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterator

import numpy as np

from bresa_core.impedance import CartesianImpedance, ImpedanceTarget
from bresa_core.stiffness import cartesian_stiffness
from bresa_core.trajectory import LinearTrajectory

MINOR_ACTIONS = ("reference", "from_tip")
"""The definitions of a_hat's (dx, dy): ``TrajectoryConfig.minor_action``."""


@dataclass(frozen=True)
class TrajectoryConfig:
    """How an action is executed (Sec. IV-B.2; the speed and tolerance are not in the paper)."""

    speed: float = 0.1
    """Speed of the linear reference (m/s)."""
    tolerance: float = 0.002
    """An action ends when the tip is within this of its target (m)."""
    minor_action_size: float = 0.002
    """Path length of the reference segment that forms a minor action a_hat (m)."""
    minor_action: str = "reference"
    """What a_hat's (dx, dy) is: ``reference``, the reference's displacement over its next
    ``minor_action_size`` of path (the paper's intermediate action); ``from_tip``, the displacement from
    the tip to the reference that far ahead, i.e. where the impedance law pulls the tip (the tip lags the
    reference, by about 12 mm at 0.1 m/s, so once the reference has stopped at a target behind a wall,
    ``reference`` gives a_hat = 0 while the tip still moves into the wall). At the start of an action both
    measure from the same point as the action's own dp, which the offline tuples hold."""
    kz: float = 750.0
    """Fixed translational stiffness along z (N/m)."""
    kr: tuple[float, ...] = (100.0, 100.0, 0.0)
    """Fixed rotational stiffness (Nm/rad)."""
    dt: float = 0.001
    """Control period (s)."""

    def __post_init__(self) -> None:
        for name in ("speed", "tolerance", "minor_action_size", "kz", "dt"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        if len(self.kr) != 3 or not all(k >= 0 for k in self.kr):
            raise ValueError(f"kr must be 3 values >= 0, got {self.kr}")
        if self.minor_action not in MINOR_ACTIONS:
            raise ValueError(f"minor_action must be one of {', '.join(MINOR_ACTIONS)}, got {self.minor_action!r}")


class TrajectoryController:
    """Executes actions on a ``CartesianImpedance``; the orientation and the tip height are fixed targets."""

    def __init__(self, impedance: CartesianImpedance, config: TrajectoryConfig, rotation: np.ndarray, tip_z: float):
        self.impedance, self.config = impedance, config
        self.rotation = np.array(rotation, dtype=np.float64)
        """R_d (3, 3): the fixed orientation target of the peg (world)."""
        self._oriented = ImpedanceTarget(np.zeros(3), self.rotation, np.zeros(3), np.zeros((6, 6)))
        """Checks R_d once; every action's target is made from it (``ImpedanceTarget.at_rest``)."""
        self.tip_z = float(tip_z)
        """z of every action's target (m): the peg tip's height above the maze floor."""
        self.state = np.zeros(12)
        """s_hat: tip position (3), linear velocity (3), F/T force (3) and torque (3), world axes."""
        self.tau = np.zeros(7)
        """The last commanded torque (the rate limit's reference)."""
        self._trajectory: LinearTrajectory | None = None
        self._target: ImpedanceTarget | None = None
        self._minor = np.zeros(4)
        self._tick = 0
        self._steady_until = -1
        self._from_tip: tuple[float, ...] | None = None
        """(start x, y, u x, y, step, L, ticks, minor_action_size) as floats, with ``minor_action: from_tip``."""

    def observe(self, q: np.ndarray, dq: np.ndarray, wrench: np.ndarray) -> np.ndarray:
        """The kinematics of this tick (Pinocchio) and the F/T wrench (6,) (world axes) -> s_hat (12,)."""
        self.impedance.forward(q, dq, wrench, self.state)
        return self.state

    @property
    def position(self) -> np.ndarray:
        return self.state[:3]

    @property
    def stiffness(self) -> np.ndarray | None:
        """K (6, 6), world axes, of the action or hold being tracked (None before the first)."""
        return None if self._target is None else self._target.stiffness

    @property
    def ticks(self) -> int:
        """Ticks commanded since the action started."""
        return self._tick

    def start(self, action: np.ndarray, hold: bool = False, stiffness: np.ndarray | None = None) -> None:
        """Begin ``action`` = (dx, dy, K1, K2) from the current tip position, toward z = ``tip_z``
        (with ``hold``, the current z: holding never moves the tip up or down). ``stiffness`` (6, 6), from
        ``cartesian_stiffness``, replaces the one that K1, K2 and dx, dy make (a hold keeps its action's)."""
        c = self.config
        start = self.state[:3].copy()
        target = np.array([start[0] + action[0], start[1] + action[1], start[2] if hold else self.tip_z])
        self._trajectory = LinearTrajectory(start, target, c.speed, c.dt)
        if stiffness is None:
            stiffness = cartesian_stiffness(action[:2], action[2], action[3], c.kz, tuple(c.kr))
        self._target = self._oriented.at_rest(target, stiffness)
        self._minor[:2] = self._trajectory.segment(0, c.minor_action_size)[:2]
        self._minor[2:] = action[2:]
        self._tick = 0
        traj = self._trajectory
        # the ticks with a whole minor action of path ahead all have the a_hat of tick 0 (``reference``)
        steady = c.minor_action == "reference" and traj.ticks
        self._steady_until = math.floor((traj.length - c.minor_action_size) / traj.step) if steady else -1
        self._from_tip = None
        if c.minor_action == "from_tip":  # (floats: numpy scalars' arithmetic costs microseconds at 1 kHz)
            (sx, sy, _), (ux, uy, _) = traj.start.tolist(), traj.direction.tolist()
            self._from_tip = (sx, sy, ux, uy, traj.step, traj.length, traj.ticks, c.minor_action_size)

    def move_to(self, target, stiffness: float, speed: float) -> None:
        """A straight line from the current tip position to ``target`` (3,) (any z) at ``speed``, with K1 = K2 =
        ``stiffness`` (homing: ``bresa_controller.homing``); ``arrived`` says when it is there."""
        c = self.config
        start = self.state[:3].copy()
        self._trajectory = LinearTrajectory(start, target, speed, c.dt)
        self._target = self._oriented.at_rest(
            self._trajectory.target, cartesian_stiffness((1.0, 0.0), stiffness, stiffness, c.kz, tuple(c.kr))
        )
        self._minor[:] = (0.0, 0.0, stiffness, stiffness)
        self._tick, self._steady_until, self._from_tip = 0, -1, None

    def arrived(self, tolerance: float) -> bool:
        """The reference is at its target and the tip within ``tolerance`` (m) of it."""
        traj = self._trajectory
        return (
            traj is not None
            and self._tick >= traj.ticks
            and math.dist(traj.target_xyz, self.state[:3].tolist()) < tolerance
        )

    def hold(self) -> None:
        """Track the current tip position with the last action's stiffness, K1 still along its dp and K2
        across it (after a reflex, between actions), or K1 = K2 = 1000 N/m (at start-up)."""
        if self._target is None:
            self.start(np.array([0.0, 0.0, 1000.0, 1000.0]), hold=True)
        else:
            k1, k2 = self._minor[2:]
            self.start(np.array([0.0, 0.0, k1, k2]), hold=True, stiffness=self._target.stiffness)

    def sent_zero(self) -> None:
        """Zero torque went out instead of this tick's command (a stale state): the next command's rate
        limit starts from zero, not from a torque that was never sent."""
        self.tau = np.zeros(7)

    def minor_action(self) -> np.ndarray | None:
        """a_hat (4,) for the next tick, or None when the action is done (target reached)."""
        traj = self._trajectory
        if traj is None:
            return None
        if self._tick <= self._steady_until:  # a whole minor action of path ahead: a_hat is unchanged
            return self._minor.copy()
        if self._tick >= traj.ticks and self.arrived(self.config.tolerance):  # (not there before its ticks)
            return None
        c = self.config
        if c.minor_action == "from_tip":  # the reference minor_action_size ahead, from the tip
            if self._from_tip is None:  # (a hold or a move: start() did not make the floats)
                sx, sy, ux, uy = (*traj.start[:2].tolist(), *traj.direction[:2].tolist())
                step, length, ticks, size = traj.step, traj.length, traj.ticks, c.minor_action_size
            else:
                sx, sy, ux, uy, step, length, ticks, size = self._from_tip
            k = self._tick  # traj.arc_length(k), k >= 0
            ahead = min((length if k >= ticks else k * step) + size, length)
            state, minor = self.state, self._minor
            minor[0] = sx + ux * ahead - state.item(0)
            minor[1] = sy + uy * ahead - state.item(1)  # (item: a float without the slice and list)
        else:
            self._minor[:2] = traj.segment(self._tick, c.minor_action_size)[:2]
        return self._minor.copy()

    def minor_actions(self, action: np.ndarray) -> Iterator[np.ndarray]:
        """``intermediate_action`` of the plant hooks: start ``action``, then one a_hat per tick until done."""
        self.start(action)
        while (minor := self.minor_action()) is not None:
            yield minor

    def executed_action(self, action: np.ndarray, start_position: np.ndarray, a_max: float) -> np.ndarray:
        """a' = (p_{k+1} - p_k in x, y, within [-a_max, a_max]; K1, K2) (Sec. III-C)."""
        moved = np.clip(self.state[:2] - start_position[:2], -a_max, a_max)
        return np.array([moved[0], moved[1], action[2], action[3]])

    def command(self) -> np.ndarray:
        """Advance the reference one tick; tau (7,) toward it, saturated and rate-limited."""
        self._tick += 1
        self.tau = self.impedance.trajectory_torque(self._target, self.tau, self._trajectory, self._tick)
        return self.tau

    def reset(self) -> None:
        """Forget the action and the last torque (a new episode)."""
        self._trajectory, self._target, self._tick = None, None, 0
        self.tau = np.zeros(7)
