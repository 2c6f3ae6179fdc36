"""JointState, Wrench and EffortCommand through their ROS messages and the wire."""

import math

import numpy as np
import pytest
from geometry_msgs.msg import WrenchStamped
from sensor_msgs.msg import JointState as JointStateMsg
from std_msgs.msg import Float64MultiArray

from bresa_msgs_py.contract import ContractError
from bresa_msgs_py.robot import PANDA_JOINTS, EffortCommand, JointState, Wrench

Q = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
DQ = np.linspace(-0.3, 0.3, 7)
TAU = np.arange(7, dtype=float) - 3.0


def driver_msg(names, position, velocity, effort, sec=12, nanosec=345):
    msg = JointStateMsg(name=list(names), position=list(position), velocity=list(velocity), effort=list(effort))
    msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
    return msg


def test_panda_joints():
    assert PANDA_JOINTS == tuple(f"panda_joint{i}" for i in range(1, 8))


def test_joint_state_round_trip(wire):
    js = JointState(1_717_000_000_123_456_789, Q, DQ, TAU)
    msg = js.to_msg()
    assert list(msg.name) == list(PANDA_JOINTS)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (1_717_000_000, 123_456_789)
    for back in (JointState.from_msg(msg), JointState.from_msg(wire(msg))):
        assert back == js
        assert back.stamp_ns == 1_717_000_000_123_456_789
        np.testing.assert_array_equal(back.position, Q)
        np.testing.assert_array_equal(back.velocity, DQ)
        np.testing.assert_array_equal(back.effort, TAU)
    assert JointState(0, Q, DQ, TAU) != JointState(0, Q, DQ, TAU + 1.0)
    assert not js.position.flags.writeable


def test_joint_state_maps_by_name_with_extra_and_reordered_joints():
    order = [6, 0, 3, 5, 1, 4, 2]  # a driver's order, with the two fingers in between
    names = [PANDA_JOINTS[i] for i in order]
    names.insert(2, "panda_finger_joint1")
    names.insert(5, "panda_finger_joint2")

    def arrange(values, finger):
        out = [values[i] for i in order]
        out.insert(2, finger)
        out.insert(5, finger)
        return out

    msg = driver_msg(names, arrange(Q, 0.04), arrange(DQ, 9.0), arrange(TAU, 99.0))
    js = JointState.from_msg(msg)
    assert js.names == PANDA_JOINTS
    assert js.stamp_ns == 12_000_000_345
    np.testing.assert_array_equal(js.position, Q)
    np.testing.assert_array_equal(js.velocity, DQ)
    np.testing.assert_array_equal(js.effort, TAU)


def test_joint_state_empty_effort_reads_as_nan():
    js = JointState.from_msg(driver_msg(PANDA_JOINTS, Q, DQ, []))
    assert np.isnan(js.effort).all() and js.effort.shape == (7,)
    np.testing.assert_array_equal(js.position, Q)


@pytest.mark.parametrize(
    "msg, match",
    [
        (driver_msg(PANDA_JOINTS[:6], Q[:6], DQ[:6], TAU[:6]), r"name lacks joints \['panda_joint7'\]"),
        (driver_msg(PANDA_JOINTS, Q[:6], DQ, TAU), "position has 6 values for 7 joint names"),
        (driver_msg(PANDA_JOINTS, Q, [], TAU), "velocity has 0 values for 7 joint names"),
        (driver_msg(PANDA_JOINTS, Q, DQ, TAU[:3]), "effort has 3 values for 7 joint names"),
        (driver_msg((*PANDA_JOINTS, "panda_joint1"), [*Q, 0.0], [*DQ, 0.0], [*TAU, 0.0]), "name has repeated joints"),
        (driver_msg(PANDA_JOINTS, [*Q[:6], math.nan], DQ, TAU), r"position must be finite, got \[.*nan\]"),
        (driver_msg(PANDA_JOINTS, Q, [math.inf, *DQ[1:]], TAU), r"velocity must be finite, got \[inf"),
        (driver_msg(PANDA_JOINTS, Q, DQ, TAU, sec=-1), "stamp.sec must be >= 0, got -1"),
        (WrenchStamped(), "expected a sensor_msgs.msg._joint_state.JointState, got WrenchStamped"),
    ],
)
def test_joint_state_rejects(msg, match):
    with pytest.raises(ContractError, match=match):
        JointState.from_msg(msg)


def test_joint_state_constructor_rejects():
    with pytest.raises(ContractError, match=r"position must have shape \(7,\), got shape \(6,\)"):
        JointState(0, Q[:6], DQ, TAU)
    with pytest.raises(ContractError, match="names must be unique"):
        JointState(0, Q, DQ, TAU, names=("a",) * 7)
    with pytest.raises(ContractError, match="names must be 7 str"):
        JointState(0, Q, DQ, TAU, names=PANDA_JOINTS[:6])
    with pytest.raises(ContractError, match="stamp_ns must be an integer, got 1.5"):
        JointState(1.5, Q, DQ, TAU)


def test_wrench_round_trip(wire):
    w = Wrench(5_000_001, "ft_sensor_link", [1.0, -2.0, 30.5], [0.1, 0.2, -0.3])
    msg = w.to_msg()
    assert msg.header.frame_id == "ft_sensor_link"
    assert (msg.wrench.force.z, msg.wrench.torque.x) == (30.5, 0.1)
    for back in (Wrench.from_msg(msg), Wrench.from_msg(wire(msg))):
        assert back == w
        assert back.frame_id == "ft_sensor_link" and back.stamp_ns == 5_000_001
        np.testing.assert_array_equal(back.force, [1.0, -2.0, 30.5])
        np.testing.assert_array_equal(back.torque, [0.1, 0.2, -0.3])


def test_wrench_rejects():
    msg = Wrench(0, "ft", [0, 0, 0], [0, 0, 0]).to_msg()
    msg.wrench.force.y = math.nan
    with pytest.raises(ContractError, match=r"force must be finite, got \[0.0, nan, 0.0\]"):
        Wrench.from_msg(msg)
    msg.wrench.force.y, msg.wrench.torque.z = 0.0, -math.inf
    with pytest.raises(ContractError, match="torque must be finite"):
        Wrench.from_msg(msg)
    with pytest.raises(ContractError, match=r"force must have shape \(3,\)"):
        Wrench(0, "ft", [0, 0], [0, 0, 0])
    with pytest.raises(ContractError, match="frame_id must be a str, got None"):
        Wrench(0, None, [0, 0, 0], [0, 0, 0])


def test_effort_command_round_trip(wire):
    cmd = EffortCommand(TAU)
    msg = cmd.to_msg()
    assert list(msg.data) == TAU.tolist() and list(msg.layout.dim) == []
    for back in (EffortCommand.from_msg(msg), EffortCommand.from_msg(wire(msg))):
        assert back == cmd
        np.testing.assert_array_equal(back.effort, TAU)


def test_effort_command_rejects():
    with pytest.raises(ContractError, match=r"effort must have shape \(7,\), got shape \(6,\)"):
        EffortCommand.from_msg(Float64MultiArray(data=TAU[:6].tolist()))
    with pytest.raises(ContractError, match=r"effort must be finite, got \[nan"):
        EffortCommand.from_msg(Float64MultiArray(data=[math.nan, *TAU[1:]]))
    with pytest.raises(ContractError, match=r"effort must have shape \(7,\), got shape \(8,\)"):
        EffortCommand([0.0] * 8)
