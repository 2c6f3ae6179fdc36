"""The robot's streams at 1 kHz: joint state, wrist wrench and joint effort commands.

They travel on the messages the Franka driver, the F/T sensor driver and ros2_control already use
(sensor_msgs/JointState, geometry_msgs/WrenchStamped, std_msgs/Float64MultiArray), so the controller
runs unchanged against the simulator or the real arm.
"""

from __future__ import annotations

import array
from dataclasses import dataclass

import numpy as np

from bresa_msgs_py import cdr
from bresa_msgs_py.contract import (
    MAX_STAMP_NS,
    ContractError,
    Record,
    count,
    from_stamp,
    require_type,
    text,
    to_stamp,
    vector,
)


def doubles(values: np.ndarray) -> array.array:
    """A float64 array as the array.array('d') that a float64[] message field stores: assigned as is
    (a list is checked value by value by the field's setter, which adds up at 1 kHz)."""
    return array.array("d", np.ascontiguousarray(values, dtype=np.float64).tobytes())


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
        if self.names is not PANDA_JOINTS:  # (the default is valid)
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

    def to_msg(self, msg=None):
        """As a sensor_msgs/JointState (frame_id empty, as joint_state_broadcaster sends it); into ``msg``
        when given (a publisher's reused message: publish serializes it at once)."""
        from sensor_msgs.msg import JointState as JointStateMsg

        msg = JointStateMsg() if msg is None else msg
        msg.header.stamp = to_stamp(self.stamp_ns)
        msg.name = list(self.names)
        msg.position = doubles(self.position)
        msg.velocity = doubles(self.velocity)
        msg.effort = doubles(self.effort)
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
        return cls._read(
            from_stamp(msg.header.stamp),
            tuple(msg.name),
            np.array(msg.position, dtype=np.float64),
            np.array(msg.velocity, dtype=np.float64),
            np.array(msg.effort, dtype=np.float64),
            names,
        )

    def to_cdr(self) -> bytes:
        """The serialized sensor_msgs/JointState of ``to_msg`` (for a raw publisher, ``bresa_msgs_py.cdr``)."""
        template = _template(_JOINT_STATE_TEMPLATES, self.names, cdr.JointStateTemplate)
        return template.encode(self.stamp_ns, self.position, self.velocity, self.effort)

    @classmethod
    def from_cdr(cls, data: bytes, names: tuple[str, ...] = PANDA_JOINTS) -> "JointState":
        """``from_msg`` of a serialized sensor_msgs/JointState (a raw subscription's bytes); the same checks,
        and a ContractError for bytes that are not a JointState."""
        return cls._read(*cdr.read_joint_state(data), names)

    @classmethod
    def _read(
        cls,
        stamp_ns: int,
        msg_names: tuple[str, ...],
        position: np.ndarray,
        velocity: np.ndarray,
        effort: np.ndarray,
        names: tuple[str, ...],
    ) -> "JointState":
        """The record of a message's fields; the float64 arrays are the caller's to give (they are kept)."""
        key = (msg_names, names)
        pick = _LAYOUTS.get(key)
        if pick is None:  # a layout seen for the first time: checked once, then remembered
            pick = _layout(msg_names, names)
            if len(_LAYOUTS) < _MAX_LAYOUTS:
                _LAYOUTS[key] = pick
        n = len(msg_names)
        for field, values in (("position", position), ("velocity", velocity), ("effort", effort)):
            length = len(values)
            if length != n and not (field == "effort" and length == 0):
                raise ContractError(f"{field} has {length} values for {n} joint names")
        if not len(effort):
            effort = np.full(n, np.nan)
        if pick is not _IN_ORDER:
            position, velocity, effort = position[pick], velocity[pick], effort[pick]
        for name, values in (("position", position), ("velocity", velocity)):
            if not np.isfinite(values).all():
                raise ContractError(f"{name} must be finite, got {values.tolist()}")
        for values in (position, velocity, effort):
            values.setflags(write=False)
        record = object.__new__(cls)  # the fields are checked above: no second pass through __post_init__
        for field, value in (
            ("stamp_ns", stamp_ns),
            ("position", position),
            ("velocity", velocity),
            ("effort", effort),
            ("names", names),
        ):
            object.__setattr__(record, field, value)
        return record


_JOINT_STATE_TEMPLATES: dict[tuple[str, ...], cdr.JointStateTemplate] = {}
_WRENCH_TEMPLATES: dict[str, cdr.WrenchTemplate] = {}
"""The serialized layouts of the published messages, per joint names and per frame_id."""
_MAX_TEMPLATES = 64


def _template(cache: dict, key, make):
    """The template of ``key`` from ``cache``, made (and kept, up to ``_MAX_TEMPLATES``) on first use."""
    template = cache.get(key)
    if template is None:
        template = make(key)
        if len(cache) < _MAX_TEMPLATES:
            cache[key] = template
    return template


_IN_ORDER = slice(None)
"""The pick of a message whose joints are ``names``, in order."""
_LAYOUTS: dict[tuple[tuple[str, ...], tuple[str, ...]], slice | list[int]] = {}
"""(message joint names, wanted names) -> the pick of the wanted joints: a driver sends one layout."""
_MAX_LAYOUTS = 64


def _layout(msg_names: tuple[str, ...], names: tuple[str, ...]) -> slice | list[int]:
    """The indices of ``names`` in ``msg_names``; ContractError on repeated or missing joints, or on
    ``names`` that are not N_JOINTS unique strings."""
    if (
        not isinstance(names, tuple)
        or len(names) != N_JOINTS
        or not all(isinstance(n, str) for n in names)
        or len(set(names)) != N_JOINTS
    ):
        raise ContractError(f"names must be {N_JOINTS} unique str, got {names!r}")
    index = {name: i for i, name in enumerate(msg_names)}
    if len(index) != len(msg_names):
        raise ContractError(f"name has repeated joints: {list(msg_names)}")
    missing = [name for name in names if name not in index]
    if missing:
        raise ContractError(f"name lacks joints {missing}, got {list(msg_names)}")
    if msg_names == names:
        return _IN_ORDER
    return [index[name] for name in names]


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

    def to_msg(self, msg=None):
        """As a geometry_msgs/WrenchStamped; into ``msg`` when given (a reused message)."""
        from geometry_msgs.msg import WrenchStamped

        msg = WrenchStamped() if msg is None else msg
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
        # float64 fields: the types hold
        return cls._read(from_stamp(msg.header.stamp), msg.header.frame_id, np.array([f.x, f.y, f.z, t.x, t.y, t.z]))

    def to_cdr(self) -> bytes:
        """The serialized geometry_msgs/WrenchStamped of ``to_msg`` (``bresa_msgs_py.cdr``)."""
        template = _template(_WRENCH_TEMPLATES, self.frame_id, cdr.WrenchTemplate)
        return template.encode(self.stamp_ns, np.concatenate([self.force, self.torque]))

    @classmethod
    def from_cdr(cls, data: bytes) -> "Wrench":
        """``from_msg`` of a serialized geometry_msgs/WrenchStamped (a raw subscription's bytes)."""
        return cls._read(*cdr.read_wrench(data))

    @classmethod
    def _read(cls, stamp_ns: int, frame_id: str, wrench: np.ndarray) -> "Wrench":
        force, torque = wrench[:3].copy(), wrench[3:].copy()
        for name, values in (("force", force), ("torque", torque)):
            if not np.isfinite(values).all():
                raise ContractError(f"{name} must be finite, got {values.tolist()}")
            values.setflags(write=False)
        record = object.__new__(cls)  # the fields are checked above: no second pass through __post_init__
        for field, value in (("stamp_ns", stamp_ns), ("frame_id", frame_id), ("force", force), ("torque", torque)):
            object.__setattr__(record, field, value)
        return record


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

        msg = Float64MultiArray()
        msg.data = doubles(self.effort)
        return msg

    @classmethod
    def from_msg(cls, msg) -> "EffortCommand":
        """Reads ``data``; the layout is ignored, as ros2_control ignores it."""
        from std_msgs.msg import Float64MultiArray

        require_type(msg, Float64MultiArray)
        return cls(np.asarray(msg.data, dtype=np.float64))

    def to_cdr(self) -> bytes:
        """The serialized std_msgs/Float64MultiArray of ``to_msg`` (``bresa_msgs_py.cdr``)."""
        return cdr.float64_array(self.effort)

    @classmethod
    def from_cdr(cls, data: bytes) -> "EffortCommand":
        """``from_msg`` of a serialized std_msgs/Float64MultiArray (a raw subscription's bytes)."""
        return cls(cdr.read_float64_array(data, limit=N_JOINTS * 16))
