"""The 1 kHz messages as the CDR bytes that ROS 2 puts on the wire, for raw publishers and subscriptions.

rclpy turns a Python message into a C struct and then into CDR on every publish, and back on every
take. A raw subscription (``create_subscription(..., raw=True)``) hands its callback the serialized
bytes and ``publish`` takes bytes, so the nodes' 1 kHz topics skip that conversion and its cost on every
round trip and publish (docs/graph_benchmarks.md has the ratio).

This module writes and reads those bytes for sensor_msgs/JointState, geometry_msgs/WrenchStamped,
std_msgs/Float64MultiArray and rosgraph_msgs/Clock: plain CDR (XCDR1) as rmw_fastrtps and the other
ROS 2 rmw implementations encode it. A 4-byte encapsulation header (0x0001 little endian, 0x0000 big
endian; then two option bytes), then the fields in order, each primitive aligned to its size counted
from the end of the header; a string is a uint32 length (with the NUL), its bytes and a NUL; a sequence
a uint32 count and its elements. The writers give the bytes of ``rclpy.serialization.serialize_message``
(up to padding, which CDR leaves undefined) and the readers take any valid encoding of the type, so
other ROS 2 tools and the robot's drivers read and write the topics unchanged (tests check both ways).
"""

from __future__ import annotations

import struct

import numpy as np

from bresa_msgs_py.contract import NS_PER_S, ContractError

_HEADER = 4
_LITTLE, _BIG = b"\x00\x01", b"\x00\x00"


def _stamp_ns(sec: int, nanosec: int) -> int:
    if sec < 0:
        raise ContractError(f"stamp.sec must be >= 0, got {sec}")
    if nanosec >= NS_PER_S:
        raise ContractError(f"stamp.nanosec must be < {NS_PER_S}, got {nanosec}")
    return sec * NS_PER_S + nanosec


class Reader:
    """Reads one CDR message from ``data``; a ContractError names what is malformed or truncated."""

    __slots__ = ("data", "offset", "order")

    def __init__(self, data: bytes, what: str):
        if len(data) < _HEADER or data[:2] not in (_LITTLE, _BIG):
            raise ContractError(f"{what}: not a CDR message (encapsulation {bytes(data[:2]).hex() or 'missing'})")
        self.data, self.offset = data, _HEADER
        self.order = "<" if data[:2] == _LITTLE else ">"

    def _align(self, size: int) -> int:
        self.offset += -(self.offset - _HEADER) % size
        end = self.offset + size
        if end > len(self.data):
            raise ContractError(f"truncated CDR message: {len(self.data)} bytes, a field needs {end}")
        return self.offset

    def u32(self) -> int:
        start = self._align(4)
        self.offset += 4
        return struct.unpack_from(self.order + "I", self.data, start)[0]

    def i32(self) -> int:
        start = self._align(4)
        self.offset += 4
        return struct.unpack_from(self.order + "i", self.data, start)[0]

    def string(self) -> str:
        n = self.u32()
        start, end = self.offset, self.offset + n
        if n == 0 or end > len(self.data) or self.data[end - 1] != 0:
            raise ContractError(f"malformed CDR string of length {n} at byte {start}")
        self.offset = end
        try:
            return bytes(self.data[start : end - 1]).decode()
        except UnicodeDecodeError as exc:
            raise ContractError(f"CDR string at byte {start} is not UTF-8: {exc}") from None

    def float64(self, n: int) -> np.ndarray:
        """``n`` float64 values (a new, writable array)."""
        if n == 0:
            return np.zeros(0)
        start = self._align(8)
        end = start + 8 * n
        if end > len(self.data):
            raise ContractError(f"truncated CDR message: {len(self.data)} bytes, {n} float64 need {end}")
        self.offset = end
        return np.frombuffer(self.data, self.order + "f8", n, start).astype(np.float64)

    def float64_sequence(self, limit: int = 1 << 20) -> np.ndarray:
        n = self.u32()
        if n > limit:
            raise ContractError(f"a float64 sequence of {n} values (at most {limit})")
        return self.float64(n)

    def stamp_ns(self) -> int:
        """builtin_interfaces/Time as nanoseconds; negative seconds or nanosec >= 1e9 are rejected."""
        return _stamp_ns(self.i32(), self.u32())


class Writer:
    """Builds one little-endian CDR message (what rclpy's rmw writes here), and beside it a mask of the
    bytes that fix its layout (lengths, counts, string bytes) against those that vary from message to
    message or are undefined (stamps, float64 values, padding): a ``Layout``."""

    __slots__ = ("buf", "fixed")

    def __init__(self):
        self.buf = bytearray(b"\x00\x01\x00\x00")
        self.fixed = bytearray(b"\xff\xff\x00\x00")  # (the option bytes are not the layout's)

    def _put(self, raw: bytes, fixed: bool) -> None:
        self.buf += raw
        self.fixed += (b"\xff" if fixed else b"\x00") * len(raw)

    def _align(self, size: int) -> None:
        self._put(bytes(-(len(self.buf) - _HEADER) % size), False)

    def u32(self, value: int) -> "Writer":
        self._align(4)
        self._put(struct.pack("<I", value), True)
        return self

    def string(self, value: str) -> "Writer":
        raw = value.encode()
        self.u32(len(raw) + 1)
        self._put(raw + b"\x00", True)
        return self

    def float64(self, values) -> int:
        """Appends the values (aligned); returns their byte offset, where a template refills them."""
        self._align(8)
        start = len(self.buf)
        self._put(np.ascontiguousarray(values, dtype="<f8").tobytes(), False)
        return start

    def stamp(self, ns: int) -> "Writer":
        self._align(4)
        sec, nanosec = divmod(ns, NS_PER_S)
        self._put(struct.pack("<iI", sec, nanosec), False)
        return self

    def layout(self) -> "Layout":
        return Layout(bytes(self.buf), bytes(self.fixed))


class Layout:
    """Recognizes the messages of one layout at once: same length, and the same bytes wherever the
    layout's ``fixed`` mask is set (one big-integer AND and compare, instead of walking the
    strings of a JointState's names in Python)."""

    __slots__ = ("length", "_mask", "_expected")

    def __init__(self, example: bytes, fixed: bytes):
        self.length = len(example)
        self._mask = int.from_bytes(fixed, "little")
        self._expected = int.from_bytes(example, "little") & self._mask

    def matches(self, data: bytes) -> bool:
        return len(data) == self.length and int.from_bytes(data, "little") & self._mask == self._expected


_STAMP = struct.Struct("<iI")
"""sec, nanosec at the start of every stamped message's payload."""


def _stamp_into(buf: bytearray, ns: int) -> None:
    sec, nanosec = divmod(ns, NS_PER_S)
    _STAMP.pack_into(buf, _HEADER, sec, nanosec)


class JointStateTemplate:
    """The CDR of sensor_msgs/JointState for one frame_id, joint names and array lengths (an effort array
    may be empty): built once, then each message refills the stamp and the arrays (``encode``) or is
    recognized and read at fixed offsets (``read``)."""

    def __init__(self, names: tuple[str, ...], frame_id: str = "", efforts: bool = True):
        self.names, self.n = tuple(names), len(names)
        w = Writer().stamp(0).string(frame_id).u32(self.n)
        for name in names:
            w.string(name)
        offsets = []
        for field in range(3):
            n = self.n if field < 2 or efforts else 0
            w.u32(n)
            offsets.append(w.float64(np.zeros(n)) if n else -1)
        self._template, self._offsets = bytes(w.buf), tuple(offsets)
        self.layout = w.layout()

    def encode(self, stamp_ns: int, position: np.ndarray, velocity: np.ndarray, effort: np.ndarray) -> bytes:
        buf = bytearray(self._template)
        _stamp_into(buf, stamp_ns)
        size = 8 * self.n
        for offset, values in zip(self._offsets, (position, velocity, effort)):
            raw = np.ascontiguousarray(values, dtype="<f8").tobytes()
            if len(raw) != size or offset < 0:
                raise ContractError(f"a joint array has {len(raw) // 8} values for {self.n} joints")
            buf[offset : offset + size] = raw
        return bytes(buf)

    def read(self, data: bytes) -> tuple[int, tuple[str, ...], np.ndarray, np.ndarray, np.ndarray]:
        """``read_joint_state`` of a message that ``layout`` matches."""
        arrays = [
            np.frombuffer(data, "<f8", self.n, offset).copy() if offset >= 0 else np.zeros(0)
            for offset in self._offsets
        ]
        return (_read_stamp(data), self.names, *arrays)


def _read_stamp(data: bytes) -> int:
    """The stamp of a little-endian stamped message (it starts the payload)."""
    return _stamp_ns(*_STAMP.unpack_from(data, _HEADER))


class _Seen:
    """The templates of the layouts read so far, by message length (a driver sends one), at most 64."""

    def __init__(self):
        self._by_length: dict[int, object] = {}

    def read(self, data: bytes, parse):
        """The record of ``data``: read at the offsets of a layout seen before, or else ``parse(data)``,
        which returns the record and the template of its layout (None: a layout not to remember)."""
        template = self._by_length.get(len(data))
        if template is not None and template.layout.matches(data):
            return template.read(data)
        record, template = parse(data)
        if template is not None and template.layout.matches(data) and len(self._by_length) < 64:
            self._by_length[len(data)] = template
        return record


_JOINT_STATE_LAYOUTS = _Seen()


def read_joint_state(data: bytes) -> tuple[int, tuple[str, ...], np.ndarray, np.ndarray, np.ndarray]:
    """(stamp_ns, names, position, velocity, effort) of a sensor_msgs/JointState (frame_id is skipped).
    A layout seen before is read at its offsets; a new one is parsed field by field, then remembered."""
    return _JOINT_STATE_LAYOUTS.read(data, _parse_joint_state)


def _parse_joint_state(data: bytes):
    r = Reader(data, "sensor_msgs/JointState")
    stamp_ns = r.stamp_ns()
    frame_id = r.string()
    n = r.u32()
    if n > 4096:
        raise ContractError(f"a JointState of {n} joints")
    names = tuple(r.string() for _ in range(n))
    position, velocity, effort = (r.float64_sequence(4096), r.float64_sequence(4096), r.float64_sequence(4096))
    regular = r.order == "<" and len(position) == len(velocity) == n and len(effort) in (0, n)
    template = (
        JointStateTemplate(names, frame_id, efforts=len(effort) == n) if regular and len(set(names)) == n else None
    )
    return (stamp_ns, names, position, velocity, effort), template


class WrenchTemplate:
    """The CDR of geometry_msgs/WrenchStamped for one frame_id (``encode``, and ``read`` where ``layout``
    matches)."""

    def __init__(self, frame_id: str):
        self.frame_id = frame_id
        w = Writer().stamp(0).string(frame_id)
        self._offset = w.float64(np.zeros(6))
        self._template = bytes(w.buf)
        self.layout = w.layout()

    def encode(self, stamp_ns: int, wrench: np.ndarray) -> bytes:
        buf = bytearray(self._template)
        _stamp_into(buf, stamp_ns)
        raw = np.ascontiguousarray(wrench, dtype="<f8").tobytes()
        if len(raw) != 48:
            raise ContractError(f"a wrench has 6 values, got {len(raw) // 8}")
        buf[self._offset : self._offset + 48] = raw
        return bytes(buf)

    def read(self, data: bytes) -> tuple[int, str, np.ndarray]:
        return _read_stamp(data), self.frame_id, np.frombuffer(data, "<f8", 6, self._offset).copy()


_WRENCH_LAYOUTS = _Seen()


def read_wrench(data: bytes) -> tuple[int, str, np.ndarray]:
    """(stamp_ns, frame_id, [force, torque] (6,)) of a geometry_msgs/WrenchStamped."""
    return _WRENCH_LAYOUTS.read(data, _parse_wrench)


def _parse_wrench(data: bytes):
    r = Reader(data, "geometry_msgs/WrenchStamped")
    stamp_ns = r.stamp_ns()
    frame_id = r.string()
    wrench = r.float64(6)
    return (stamp_ns, frame_id, wrench), (WrenchTemplate(frame_id) if r.order == "<" else None)


def _empty_layout_array() -> tuple[bytes, int]:
    """A std_msgs/Float64MultiArray with no dimensions and data_offset 0 (forward_command_controller's
    input): the bytes before its data count, and where its data starts when there is any."""
    w = Writer().u32(0).u32(0)
    head = bytes(w.buf)
    return head, w.u32(1).float64(np.zeros(1))


_EMPTY_HEAD, _EMPTY_DATA_OFFSET = _empty_layout_array()
_EMPTY_PAD = bytes(_EMPTY_DATA_OFFSET - len(_EMPTY_HEAD) - 4)
_COUNT = struct.Struct("<I")


def float64_array(values: np.ndarray) -> bytes:
    """The CDR of a std_msgs/Float64MultiArray with an empty layout and ``values`` as its data."""
    raw = np.ascontiguousarray(values, dtype="<f8").reshape(-1)
    n = raw.shape[0]
    if n == 0:
        return _EMPTY_HEAD + _COUNT.pack(0)
    return _EMPTY_HEAD + _COUNT.pack(n) + _EMPTY_PAD + raw.tobytes()


def read_float64_array(data: bytes, limit: int = 1 << 20) -> np.ndarray:
    """The data of a std_msgs/Float64MultiArray; its layout is read past (ros2_control ignores it). One
    with an empty layout in little endian, what the controller and ros2_control's tools send, is read at
    its fixed offset."""
    head = len(_EMPTY_HEAD)
    if len(data) >= head + 4 and data[:2] == _LITTLE and data[_HEADER:head] == _EMPTY_HEAD[_HEADER:]:
        n = _COUNT.unpack_from(data, head)[0]
        if n and n <= limit and len(data) == _EMPTY_DATA_OFFSET + 8 * n:
            return np.frombuffer(data, "<f8", n, _EMPTY_DATA_OFFSET).copy()
        if n == 0 and len(data) in (head + 4, _EMPTY_DATA_OFFSET):  # (rclpy pads an empty one to 20 bytes)
            return np.zeros(0)
    r = Reader(data, "std_msgs/Float64MultiArray")
    dims = r.u32()
    if dims > 64:
        raise ContractError(f"a MultiArrayLayout of {dims} dimensions")
    for _ in range(dims):  # MultiArrayDimension: label, size, stride
        r.string()
        r.u32()
        r.u32()
    r.u32()  # data_offset
    return r.float64_sequence(limit)


def clock(stamp_ns: int) -> bytes:
    """The CDR of a rosgraph_msgs/Clock."""
    buf = bytearray(_HEADER + 8)
    buf[:_HEADER] = b"\x00\x01\x00\x00"
    _stamp_into(buf, stamp_ns)
    return bytes(buf)
