"""The robot's streams at 1 kHz: joint state, wrist wrench and joint effort commands.

They travel on the messages the Franka driver, the F/T sensor driver and ros2_control already use
(sensor_msgs/JointState, geometry_msgs/WrenchStamped, std_msgs/Float64MultiArray), so the controller
runs unchanged against the simulator or the real arm.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bresa_msgs_py.contract import (
    MAX_STAMP_NS, ContractError, Record, count, from_stamp, require_type, text, to_stamp, vector,
)

PANDA_JOINTS: tuple[str, ...] = tuple(f"panda_joint{i}" for i in range(1, 8))
"""The arm's joints in the order of every (7,) array of the contract."""
N_JOINTS = len(PANDA_JOINTS)


@dataclass(frozen=True, eq=False)
class JointState(Record):
    """The arm's joint state <-> sensor_msgs/JointState; arrays in the order of ``names``."""

    stamp_ns: int
    """Time of the measurement, ns since the clock's epoch (sim time under /clock)."""
    position: np.ndarray
    """q, (7,) rad."""
    velocity: np.ndarray
    """dq, (7,) rad/s."""
    effort: np.ndarray
    """Measured joint torques, (7,) Nm; NaN where the driver does not measure them."""
    names: tuple[str, ...] = PANDA_JOINTS
    """The 7 joint names, unique."""

    def __post_init__(self) -> None:
        names = tuple(self.names) if isinstance(self.names, (tuple, list)) else self.names
        if not isinstance(names, tuple) or len(names) != N_JOINTS or not all(isinstance(n, str) for n in names):
            raise ContractError(f"names must be {N_JOINTS} str, got {self.names!r}")
        if len(set(names)) != N_JOINTS:
            raise ContractError(f"names must be unique, got {names!r}")
        object.__setattr__(self, "names", names)
        object.__setattr__(self, "stamp_ns", count("stamp_ns", self.stamp_ns, MAX_STAMP_NS))
        object.__setattr__(self, "position", vector("position", self.position, N_JOINTS))
        object.__setattr__(self, "velocity", vector("velocity", self.velocity, N_JOINTS))
        object.__setattr__(self, "effort", vector("effort", self.effort, N_JOINTS, finite=False))

    def to_msg(self):
        """As a sensor_msgs/JointState (frame_id empty, as joint_state_broadcaster sends it)."""
        from sensor_msgs.msg import JointState as JointStateMsg

        msg = JointStateMsg()
        msg.header.stamp = to_stamp(self.stamp_ns)
        msg.name = list(self.names)
        msg.position = self.position.tolist()
        msg.velocity = self.velocity.tolist()
        msg.effort = self.effort.tolist()
        return msg

    @classmethod
    def from_msg(cls, msg, names: tuple[str, ...] = PANDA_JOINTS) -> "JointState":
        """The joints ``names`` picked by name from ``msg``, which may hold more joints in any order.

        An empty effort array (allowed by sensor_msgs/JointState: "not available") reads as NaN.
        Raises ContractError on a missing or repeated joint, an array whose length differs from
        ``msg.name``, or a non-finite position or velocity.
        """
        from sensor_msgs.msg import JointState as JointStateMsg

        require_type(msg, JointStateMsg)
        n = len(msg.name)
        index = {name: i for i, name in enumerate(msg.name)}
        if len(index) != n:
            raise ContractError(f"name has repeated joints: {list(msg.name)}")
        for field in ("position", "velocity", "effort"):
            length = len(getattr(msg, field))
            if length != n and not (field == "effort" and length == 0):
                raise ContractError(f"{field} has {length} values for {n} joint names")
        missing = [name for name in names if name not in index]
        if missing:
            raise ContractError(f"name lacks joints {missing}, got {list(msg.name)}")
        pick = [index[name] for name in names]
        position = np.asarray(msg.position, dtype=np.float64)[pick]
        velocity = np.asarray(msg.velocity, dtype=np.float64)[pick]
        effort = np.asarray(msg.effort, dtype=np.float64)[pick] if len(msg.effort) else np.full(len(names), np.nan)
        return cls(from_stamp(msg.header.stamp), position, velocity, effort, tuple(names))


@dataclass(frozen=True, eq=False)
class Wrench(Record):
    """The wrist force/torque measurement <-> geometry_msgs/WrenchStamped."""

    stamp_ns: int
    """Time of the measurement, ns since the clock's epoch."""
    frame_id: str
    """The frame the wrench is expressed in (the sensor frame)."""
    force: np.ndarray
    """(3,) N in ``frame_id``."""
    torque: np.ndarray
    """(3,) Nm in ``frame_id``, about its origin."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "stamp_ns", count("stamp_ns", self.stamp_ns, MAX_STAMP_NS))
        object.__setattr__(self, "frame_id", text("frame_id", self.frame_id))
        object.__setattr__(self, "force", vector("force", self.force, 3))
        object.__setattr__(self, "torque", vector("torque", self.torque, 3))

    def to_msg(self):
        from geometry_msgs.msg import WrenchStamped

        msg = WrenchStamped()
        msg.header.stamp = to_stamp(self.stamp_ns)
        msg.header.frame_id = self.frame_id
        msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z = self.force.tolist()
        msg.wrench.torque.x, msg.wrench.torque.y, msg.wrench.torque.z = self.torque.tolist()
        return msg

    @classmethod
    def from_msg(cls, msg) -> "Wrench":
        from geometry_msgs.msg import WrenchStamped

        require_type(msg, WrenchStamped)
        f, t = msg.wrench.force, msg.wrench.torque
        return cls(from_stamp(msg.header.stamp), msg.header.frame_id, [f.x, f.y, f.z], [t.x, t.y, t.z])


@dataclass(frozen=True, eq=False)
class EffortCommand(Record):
    """Joint torques for JointGroupEffortController <-> std_msgs/Float64MultiArray (data only)."""

    effort: np.ndarray
    """tau, (7,) Nm in PANDA_JOINTS order (the controller's ``joints`` parameter)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "effort", vector("effort", self.effort, N_JOINTS))

    def to_msg(self):
        """A flat ``data`` of 7 values and an empty layout, as forward_command_controller reads it."""
        from std_msgs.msg import Float64MultiArray

        return Float64MultiArray(data=self.effort.tolist())

    @classmethod
    def from_msg(cls, msg) -> "EffortCommand":
        """Reads ``data``; the layout is ignored, as ros2_control ignores it."""
        from std_msgs.msg import Float64MultiArray

        require_type(msg, Float64MultiArray)
        return cls(np.asarray(msg.data, dtype=np.float64))
