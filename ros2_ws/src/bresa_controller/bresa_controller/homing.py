"""Homing: the peg back to the start of the maze under the impedance law, for resets without a person.

On the real arm an episode ends with the peg somewhere in the maze (or against a wall), and the next one
starts at the start. ``Homing`` drives a ``TrajectoryController`` along three straight legs at a slow
speed: straight up to ``clearance_z`` (above the walls), over to above the start, down to the start.
Each leg begins once the tip is within ``tolerance`` of the last one's end, so the peg enters the
channel only above the start. An episode that ended in a violation leaves the peg pressed on a wall:
the homing first holds where the peg is until the force has fallen below half of ``force_limit``
(at most ``release_time``). After that a contact force above ``force_limit`` stops it (a sphere or a
wall in the way: the controller holds, and the operator looks); so does ``timeout``. No Q_risk and no
reflex: this is not a policy action. Pure numpy, no ROS: the controller node runs one ``step()`` per
joint state.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

from bresa_core.trajectory_controller import TrajectoryController
from bresa_msgs_py.checks import require_positive


@dataclass(frozen=True)
class HomingConfig:
    """Where the start is and how to get there (not in the paper: its resets are not described)."""

    start: tuple[float, float, float] = (0.40, -0.10, 0.11)
    """The peg tip at the start (world, m): ``maze_layout.yaml``'s first centerline point, tip 10 mm above
    the floor."""
    clearance_z: float = 0.16
    """Tip height of the move over the maze (m): 20 mm above the walls' top (floor 0.10 + 0.04)."""
    speed: float = 0.05
    """Speed of the reference (m/s)."""
    stiffness: float = 1000.0
    """K1 = K2 in x-y (N/m); z keeps the controller's Kz."""
    tolerance: float = 0.003
    """A leg ends when the tip is within this of its end (m); the peg has 10 mm to each wall."""
    force_limit: float = 30.0
    """|F| above this (N) stops the homing: the constraint of the task."""
    timeout: float = 30.0
    """Seconds of ticks (at the controller's dt) before the homing gives up."""
    release_time: float = 1.0
    """At most this long (s) holding at the start of the homing for a contact to relax."""

    def __post_init__(self) -> None:
        start = tuple(float(v) for v in self.start)
        if len(start) != 3 or not all(math.isfinite(v) for v in start):
            raise ValueError(f"home start must be 3 finite numbers (x, y, z), got {self.start!r}")
        object.__setattr__(self, "start", start)
        require_positive(
            "home ", self, "clearance_z", "speed", "stiffness", "tolerance", "force_limit", "timeout", "release_time"
        )
        if self.clearance_z < start[2]:
            raise ValueError(f"home clearance_z ({self.clearance_z} m) is below the start's z ({start[2]} m)")


def homing_waypoints(position, config: HomingConfig) -> list[np.ndarray]:
    """The ends of the legs from ``position`` (3,): up to ``clearance_z`` (or stay higher), over to above
    the start, down to it; legs shorter than the tolerance are left out (at the start already: none)."""
    p = np.asarray(position, dtype=np.float64)
    z = max(float(p[2]), config.clearance_z)
    sx, sy, sz = config.start
    legs = [np.array([p[0], p[1], z]), np.array([sx, sy, z]), np.array([sx, sy, sz])]
    if math.dist(p, legs[-1]) < config.tolerance:
        return []
    if math.hypot(p[0] - sx, p[1] - sy) < config.tolerance:  # above or in the start: straight down (or up)
        return [legs[-1]]
    waypoints, last = [], p
    for leg in legs:
        if math.dist(last, leg) >= config.tolerance:
            waypoints.append(leg)
            last = leg
    return waypoints


class HomingStatus(str, enum.Enum):
    RELEASING = "releasing"
    """Holding where the peg is until a contact has relaxed."""
    RUNNING = "running"
    DONE = "done"
    CONTACT = "contact"
    TIMEOUT = "timeout"


class Homing:
    """One homing from the controller's current tip position; ``step()`` once per tick, after ``observe``."""

    def __init__(self, controller: TrajectoryController, config: HomingConfig = HomingConfig()):
        self.controller, self.config = controller, config
        self.waypoints = homing_waypoints(controller.position, config)
        self.leg = 0
        self.ticks = 0
        self.max_ticks = int(round(config.timeout / controller.config.dt))
        self.release_ticks = int(round(config.release_time / controller.config.dt))
        self.highest_z = float(controller.position[2])
        """The highest tip z seen (m), for the record."""
        self.message = ""
        """How it ended (for the service's response)."""
        self.releasing = bool(self.waypoints) and self._force() >= 0.5 * config.force_limit
        """Holding at the start until the contact force is below half the limit."""
        if self.releasing:
            controller.move_to(controller.position.copy(), config.stiffness, config.speed)
        elif self.waypoints:
            self._begin_leg()

    def _where(self) -> str:
        """The tip position, for the message of how the homing ended."""
        s = self.controller.state
        return f"({s[0]:.3f}, {s[1]:.3f}, {s[2]:.3f}) m"

    def _force(self) -> float:
        s = self.controller.state
        return math.hypot(s[6], s[7], s[8])

    def _begin_leg(self) -> None:
        c = self.config
        self.controller.move_to(self.waypoints[self.leg], c.stiffness, c.speed)

    def step(self) -> tuple[HomingStatus, np.ndarray | None]:
        """(status, this tick's torque); the torque is None once the homing has ended (the caller holds)."""
        c, ctl = self.config, self.controller
        self.highest_z = max(self.highest_z, float(ctl.state[2]))
        force = self._force()
        if self.releasing:
            if force >= 0.5 * c.force_limit and self.ticks < self.release_ticks:
                self.ticks += 1
                return HomingStatus.RELEASING, ctl.command()
            self.releasing = False
            self._begin_leg()
        if force > c.force_limit:
            self.message = (
                f"contact force {force:.1f} N > {c.force_limit:g} N at {self._where()}, leg {self.leg + 1}: holding"
            )
            return HomingStatus.CONTACT, None
        while self.leg < len(self.waypoints) and ctl.arrived(c.tolerance):
            self.leg += 1
            if self.leg < len(self.waypoints):
                self._begin_leg()
        if self.leg >= len(self.waypoints):
            self.message = f"at the start {self._where()}"
            return HomingStatus.DONE, None
        if self.ticks >= self.max_ticks:
            self.message = f"not at the start after {c.timeout:g} s: at {self._where()}, leg {self.leg + 1}: holding"
            return HomingStatus.TIMEOUT, None
        self.ticks += 1
        return HomingStatus.RUNNING, ctl.command()
