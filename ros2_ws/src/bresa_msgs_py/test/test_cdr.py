"""The serialized 1 kHz messages (``bresa_msgs_py.cdr``) against rclpy's own serialization, both ways."""

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from geometry_msgs.msg import WrenchStamped
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState as JointStateMsg
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from bresa_msgs_py import cdr
from bresa_msgs_py.contract import ContractError
from bresa_msgs_py.robot import PANDA_JOINTS, EffortCommand, JointState, Wrench

RNG = np.random.default_rng(0)


def same_up_to_padding(ours: bytes, theirs: bytes) -> bool:
    """Equal but where ours has a zero: CDR leaves padding undefined (rclpy's holds whatever the buffer
    held) and ours is zeros. The callers also check that the bytes deserialize to the same message."""
    return len(ours) == len(theirs) and all(a == b or a == 0 for a, b in zip(ours, theirs))


STAMP = 1_234_567_891_011


def joint_state():
    return JointState(STAMP, RNG.normal(size=7), RNG.normal(size=7), RNG.normal(size=7))


def test_a_joint_state_serializes_as_rclpy_does_and_reads_back():
    js = joint_state()
    data = js.to_cdr()
    msg = deserialize_message(data, JointStateMsg)
    assert JointState.from_msg(msg) == js
    assert same_up_to_padding(data, serialize_message(js.to_msg()))
    assert JointState.from_cdr(data) == js
    assert JointState.from_cdr(serialize_message(js.to_msg())) == js


@pytest.mark.parametrize("frame_id", ["", "a", "ab", "abc", "base_link_with_a_longer_name"])
def test_joint_states_from_other_publishers_read_as_their_messages_do(frame_id):
    """Any valid encoding: a frame_id and names whose lengths move the alignment, joints in another order
    and more of them, an empty effort array."""
    msg = JointStateMsg()
    msg.header.stamp = Time(sec=12, nanosec=345)
    msg.header.frame_id = frame_id
    msg.name = ["finger", *reversed(PANDA_JOINTS)]
    msg.position = RNG.normal(size=8).tolist()
    msg.velocity = RNG.normal(size=8).tolist()
    msg.effort = []
    assert JointState.from_cdr(serialize_message(msg)) == JointState.from_msg(msg)
    assert np.isnan(JointState.from_cdr(serialize_message(msg)).effort).all()


def test_bad_joint_state_bytes_are_rejected_as_their_messages_are():
    msg = joint_state().to_msg()
    msg.velocity = [0.0] * 6
    with pytest.raises(ContractError, match="velocity has 6 values"):
        JointState.from_cdr(serialize_message(msg))
    msg = joint_state().to_msg()
    msg.position = [float("nan")] + [0.0] * 6
    with pytest.raises(ContractError, match="position must be finite"):
        JointState.from_cdr(serialize_message(msg))
    data = joint_state().to_cdr()
    for bad, match in (
        (data[:-9], "truncated"),
        (b"", "not a CDR message"),
        (b"\x07\x07" + data[2:], "not a CDR"),
        (data[:4] + b"\xff\xff\xff\xff" + data[8:], "stamp.sec must be >= 0"),
    ):
        with pytest.raises(ContractError, match=match):
            JointState.from_cdr(bad)
    wrench = Wrench(STAMP, "ft", np.zeros(3), np.zeros(3)).to_cdr()
    with pytest.raises(ContractError):  # another type's bytes
        JointState.from_cdr(wrench)


def test_big_endian_cdr_reads_too():
    """The encapsulation says the byte order; a big-endian writer's message reads the same."""
    w = cdr.Writer()
    w.buf[:2] = b"\x00\x00"
    buf = bytearray(w.buf)
    import struct

    buf += struct.pack(">iI", 3, 4) + struct.pack(">I", 3) + b"ft\x00" + b"\x00"  # to 16: 8-aligned
    buf += struct.pack(">6d", 1.0, 2.0, 3.0, 4.0, 5.0, 6.0)
    w = Wrench.from_cdr(bytes(buf))
    assert w.stamp_ns == 3 * 10**9 + 4 and w.frame_id == "ft"
    np.testing.assert_array_equal(np.concatenate([w.force, w.torque]), [1, 2, 3, 4, 5, 6])


def test_a_wrench_serializes_as_rclpy_does_and_reads_back():
    for frame_id in ("", "world", "ft_sensor"):
        w = Wrench(STAMP, frame_id, RNG.normal(size=3), RNG.normal(size=3))
        data = w.to_cdr()
        assert Wrench.from_msg(deserialize_message(data, WrenchStamped)) == w
        assert same_up_to_padding(data, serialize_message(w.to_msg()))
        assert Wrench.from_cdr(serialize_message(w.to_msg())) == w
    msg = w.to_msg()
    msg.wrench.torque.z = float("inf")
    with pytest.raises(ContractError, match="torque must be finite"):
        Wrench.from_cdr(serialize_message(msg))


def test_an_effort_command_serializes_as_rclpy_does_and_reads_any_layout():
    cmd = EffortCommand(RNG.normal(size=7))
    data = cmd.to_cdr()
    assert EffortCommand.from_msg(deserialize_message(data, Float64MultiArray)) == cmd
    assert same_up_to_padding(data, serialize_message(cmd.to_msg()))
    msg = cmd.to_msg()
    msg.layout.dim = [
        MultiArrayDimension(label="joints", size=7, stride=7),
        MultiArrayDimension(label="x", size=1, stride=1),
    ]
    msg.layout.data_offset = 3
    assert EffortCommand.from_cdr(serialize_message(msg)) == cmd
    for values, match in (([0.0] * 6, "7"), ([float("nan")] + [0.0] * 6, "finite")):
        msg.data = values
        with pytest.raises(ContractError, match=match):
            EffortCommand.from_cdr(serialize_message(msg))
    assert cdr.read_float64_array(serialize_message(Float64MultiArray())).shape == (0,)


def test_an_effort_command_with_an_empty_layout_is_read_at_its_fixed_offset(monkeypatch):
    """The controller's commands (and rclpy's, with padding bytes it leaves as they fall) skip the parser."""

    def no_parser(*args):
        raise AssertionError("parsed field by field")

    monkeypatch.setattr(cdr, "Reader", no_parser)
    for n in (0, 1, 7):
        values = RNG.normal(size=n)
        msg = Float64MultiArray()
        msg.data = values.tolist()
        for data in (cdr.float64_array(values), serialize_message(msg)):
            np.testing.assert_array_equal(cdr.read_float64_array(data), values)
    with pytest.raises(AssertionError, match="field by field"):  # another layout takes the parser
        msg.layout.data_offset = 1
        cdr.read_float64_array(serialize_message(msg))


def test_a_clock_serializes_as_rclpy_does():
    msg = Clock()
    msg.clock = Time(sec=STAMP // 10**9, nanosec=STAMP % 10**9)
    assert same_up_to_padding(cdr.clock(STAMP), serialize_message(msg))
    assert deserialize_message(cdr.clock(STAMP), Clock).clock == msg.clock


def test_corrupted_bytes_parse_or_raise_a_contract_error_never_another():
    """Truncations and random byte flips of valid messages: the readers answer with a record or a
    ContractError (the node logs it and holds), never another exception."""
    rng = np.random.default_rng(7)
    msg = joint_state().to_msg()
    msg.name = list(reversed(PANDA_JOINTS))  # the field-by-field parse, not only the known layout
    samples = [
        (JointState.from_cdr, joint_state().to_cdr()),
        (JointState.from_cdr, serialize_message(msg)),
        (Wrench.from_cdr, Wrench(STAMP, "ft", np.ones(3), np.ones(3)).to_cdr()),
        (EffortCommand.from_cdr, EffortCommand(np.ones(7)).to_cdr()),
    ]
    for read, data in samples:
        for cut in range(len(data)):
            try:
                read(data[:cut])
            except ContractError:
                pass
        for _ in range(300):
            bad = bytearray(data)
            for i in rng.integers(0, len(bad), rng.integers(1, 4)):
                bad[i] = rng.integers(0, 256)
            try:
                read(bytes(bad))
            except ContractError:
                pass
