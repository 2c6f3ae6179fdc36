"""ActionCommand, ReflexEvent, ActionResult and CriticUpdate through their bresa_interfaces messages and the wire."""

import math

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from std_msgs.msg import Float64MultiArray, String

from bresa_interfaces import msg as typed
from bresa_msgs_py.contract import ContractError
from bresa_msgs_py.events import (
    PATH_MAX,
    REASONS,
    SEGMENT_FIELDS,
    SEGMENT_WIDTH,
    ActionCommand,
    ActionLimits,
    ActionResult,
    CriticUpdate,
    ReflexEvent,
    segment_fields,
    segment_row,
)

STATE = np.linspace(-1.0, 1.0, 12)
STAMP = 1_717_171_717_123_456_789


def test_action_command_round_trip(wire):
    cmd = ActionCommand(41, [0.012, -0.025], 450.5, 999.0, True, 25, STAMP)
    msg = cmd.to_msg()
    assert isinstance(msg, typed.ActionCommand)
    assert (msg.seq, msg.dp.tolist(), msg.k1, msg.k2, msg.recovery, msg.segment_every) == (
        41,
        [0.012, -0.025],
        450.5,
        999.0,
        True,
        25,
    )
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (1_717_171_717, 123_456_789)
    for back in (ActionCommand.from_msg(msg), ActionCommand.from_msg(wire(msg))):
        assert back == cmd
        assert (back.seq, back.K1, back.K2, back.recovery, back.segment_every) == (41, 450.5, 999.0, True, 25)
        assert type(back.seq) is int and type(back.recovery) is bool and type(back.segment_every) is int
        assert back.stamp_ns == STAMP
        np.testing.assert_array_equal(back.dp, [0.012, -0.025])
    np.testing.assert_array_equal(cmd.action, [0.012, -0.025, 450.5, 999.0])
    assert ActionCommand(1, [0.0, 0.0], 500.0, 500.0, False).segment_every == 0
    assert ActionCommand(1, [0.0, 0.0], 500.0, 500.0, False).stamp_ns == 0  # (not stamped)
    assert cmd != ActionCommand(41, [0.012, -0.025], 450.5, 999.0, False, 25, STAMP)
    assert ActionCommand(2**64 - 1, [0.0, 0.0], 500.0, 500.0, False).to_msg().seq == 2**64 - 1  # uint64


def test_reflex_event_round_trip(wire):
    event = ReflexEvent(7, 0.83, [0.001, 0.002, 500.0, 600.0], [0.004, -0.001, 500.0, 600.0], STAMP)
    msg = event.to_msg()
    assert isinstance(msg, typed.ReflexEvent)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (1_717_171_717, 123_456_789)
    assert (msg.seq, msg.risk, msg.minor_action.tolist()) == (7, 0.83, [0.001, 0.002, 500.0, 600.0])
    for back in (ReflexEvent.from_msg(msg), ReflexEvent.from_msg(wire(msg))):
        assert back == event
        assert back.stamp_ns == STAMP and back.risk == 0.83
        np.testing.assert_array_equal(back.minor_action, [0.001, 0.002, 500.0, 600.0])
        np.testing.assert_array_equal(back.executed_action, [0.004, -0.001, 500.0, 600.0])


@pytest.mark.parametrize("reason", REASONS)
def test_action_result_round_trip(reason, wire):
    result = ActionResult(
        2**40,
        [0.01, 0.0, 300.0, 1000.0],
        STATE,
        reason == "violation",
        reason == "success",
        reason,
        17,
        "solver diverged: |tau| = 1e9" if reason == "error" else "",
        stamp_ns=STAMP,
    )
    msg = result.to_msg()
    assert isinstance(msg, typed.ActionResult)
    assert msg.reason == REASONS.index(reason) == getattr(typed.ActionResult, reason.upper())
    assert (msg.error, msg.minor_steps, len(msg.segments)) == (result.error, 17, 0)
    for back in (ActionResult.from_msg(msg), ActionResult.from_msg(wire(msg))):
        assert back == result
        assert (back.seq, back.reason, back.minor_steps, back.error) == (2**40, reason, 17, result.error)
        assert back.done == (reason in ("violation", "success")) and back.stamp_ns == STAMP
        np.testing.assert_array_equal(back.state, STATE)
        np.testing.assert_array_equal(back.executed_action, [0.01, 0.0, 300.0, 1000.0])


def test_the_reasons_are_the_messages_constants_in_order():
    assert [getattr(typed.ActionResult, r.upper()) for r in REASONS] == list(range(len(REASONS)))


def test_a_segment_row_reads_back_field_for_field():
    rng = np.random.default_rng(0)
    s, a, s2, a2 = rng.normal(size=12), rng.normal(size=4), rng.normal(size=12), rng.normal(size=4)
    row = segment_row(s, a, s2, True, False, a2)
    assert row.shape == (SEGMENT_WIDTH,)
    f = segment_fields(row)
    for key, value in (("state", s), ("minor_action", a), ("next_state", s2), ("next_minor_action", a2)):
        np.testing.assert_array_equal(f[key], value)
    assert (f["cost"][0], f["success"][0], f["continued"][0]) == (1.0, 0.0, 1.0)
    ended = segment_fields(segment_row(s, a, s2, False, True))  # the action ended with the segment
    assert (ended["success"][0], ended["continued"][0]) == (1.0, 0.0) and not ended["next_minor_action"].any()


def test_action_result_carries_the_segments(wire):
    rows = np.arange(2 * SEGMENT_WIDTH, dtype=float).reshape(2, SEGMENT_WIDTH) / 100.0
    rows[:, 28:31] = [[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]]  # cost, success, continued
    result = ActionResult(3, [0.01, 0.0, 300.0, 1000.0], STATE, True, False, "violation", 30, "", rows)
    msg = result.to_msg()
    assert list(msg.segments) == rows.reshape(-1).tolist()
    for back in (ActionResult.from_msg(msg), ActionResult.from_msg(wire(msg))):
        assert back == result and back.segments.shape == (2, SEGMENT_WIDTH)
        first = segment_fields(back.segments[0])
        np.testing.assert_array_equal(first["state"], rows[0, :12])
        np.testing.assert_array_equal(first["next_minor_action"], rows[0, 31:])
        assert (first["cost"][0], first["continued"][0]) == (0.0, 1.0)
    assert [label for label, _ in SEGMENT_FIELDS] == [
        "state",
        "minor_action",
        "next_state",
        "cost",
        "success",
        "continued",
        "next_minor_action",
    ]
    bad = rows.copy()
    bad[0, 28] = 0.5
    with pytest.raises(ContractError, match="cost, success and continued must be 0 or 1"):
        ActionResult(3, [0.0] * 4, STATE, False, False, "timeout", 3, "", bad)
    bad[0, 28], bad[1, 0] = 0.0, math.nan
    with pytest.raises(ContractError, match="segments must be finite"):
        ActionResult(3, [0.0] * 4, STATE, False, False, "timeout", 3, "", bad)
    msg = result.to_msg()
    msg.segments = list(msg.segments) + [0.0]  # not a whole number of rows
    with pytest.raises(ContractError, match=f"segments must be rows of {SEGMENT_WIDTH} numbers, got 71 numbers"):
        ActionResult.from_msg(msg)


def test_action_result_takes_a_str_enum_reason():
    import enum

    class EndReason(str, enum.Enum):  # the shape of bresa_controller's EndReason
        REFLEX = "reflex"

    result = ActionResult(0, [0.0] * 4, STATE, False, False, EndReason.REFLEX, 0)
    assert type(result.reason) is str and result.reason == "reflex"
    assert result.to_msg().reason == typed.ActionResult.REFLEX == 2


def test_critic_update_round_trip(wire):
    update = CriticUpdate("/tmp/run/q_risk_000012.pt", 12, STAMP)
    msg = update.to_msg()
    assert isinstance(msg, typed.CriticUpdate) and (msg.path, msg.version) == ("/tmp/run/q_risk_000012.pt", 12)
    assert CriticUpdate.from_msg(msg) == update == CriticUpdate.from_msg(wire(msg))


def good(kind):
    return {
        "action": ActionCommand(1, [0.0, 0.0], 500.0, 500.0, False, 0, STAMP),
        "reflex": ReflexEvent(1, 0.5, [0.0] * 4, [0.0] * 4, STAMP),
        "result": ActionResult(1, [0.0] * 4, STATE, False, False, "timeout", 3, stamp_ns=STAMP),
        "critic": CriticUpdate("/tmp/q.pt", 3, STAMP),
    }[kind]


def tampered(kind, field, value):
    """The good message of ``kind`` with ``field`` (a dotted path; ``name[i]`` one element) set to ``value``."""
    msg = good(kind).to_msg()
    *parents, leaf = field.split(".")
    target = msg
    for name in parents:
        target = getattr(target, name)
    if "[" in leaf:
        name, index = leaf[:-1].split("[")
        values = getattr(target, name).copy()
        values[int(index)] = value
        setattr(target, name, values)
    else:
        setattr(target, leaf, value)
    return msg


DECODE = {
    "action": ActionCommand.from_msg,
    "reflex": ReflexEvent.from_msg,
    "result": ActionResult.from_msg,
    "critic": CriticUpdate.from_msg,
}


@pytest.mark.parametrize(
    "kind, msg, match",
    [
        ("action", tampered("action", "dp[0]", math.nan), r"dp must be finite, got \[nan, 0.0\]"),
        ("action", tampered("action", "k1", math.inf), "K1 must be finite, got inf"),
        ("action", tampered("action", "segment_every", 2_000_000), r"segment_every must be in \[0, 1000000\]"),
        ("action", tampered("action", "header.stamp.sec", -1), "stamp.sec must be >= 0, got -1"),
        ("action", good("reflex").to_msg(), "expected a bresa_interfaces.msg._action_command.ActionCommand"),
        ("action", Float64MultiArray(data=[1.0, 0.0, 0.0, 500.0, 500.0, 0.0]), "expected a bresa_interfaces"),
        ("critic", String(data='{"path": "/q.pt", "version": 1}'), "expected a bresa_interfaces.*CriticUpdate"),
        ("reflex", tampered("reflex", "risk", math.nan), "risk must be finite, got nan"),
        ("reflex", tampered("reflex", "minor_action[0]", math.inf), r"minor_action must be finite"),
        ("reflex", tampered("reflex", "executed_action[3]", math.nan), r"executed_action must be finite"),
        ("reflex", tampered("reflex", "header.stamp.nanosec", 10**9), r"stamp.nanosec must be < 1000000000"),
        ("result", tampered("result", "reason", 7), r"reason must be in \[0, 6\], got 7"),
        ("result", tampered("result", "state[4]", math.nan), r"state must be finite"),
        ("result", tampered("result", "segments", [math.nan] * SEGMENT_WIDTH), "segments must be finite"),
        ("result", tampered("result", "segments", [0.0] * 3), f"segments must be rows of {SEGMENT_WIDTH} numbers"),
        ("result", tampered("result", "header.stamp.sec", -(2**31)), "stamp.sec must be >= 0"),
        ("critic", tampered("critic", "path", ""), "path must not be empty"),
        ("critic", tampered("critic", "path", "Ω/../" * 2000), f"path must be shorter than {PATH_MAX} bytes"),
        ("critic", tampered("critic", "version", 2**63), r"version must be in \[0, 9223372036854775807\]"),
    ],
)
def test_event_rejects(kind, msg, match):
    with pytest.raises(ContractError, match=match):
        DECODE[kind](msg)


@pytest.mark.parametrize("seq, answer", [(7, 7), (2**64 - 1, 2**64 - 1)])
def test_a_rejected_action_is_answered_with_its_seq(seq, answer):
    """The controller answers a rejected action with ``seq_of_rejected``: it never raises, and a message
    without a seq (another type) is answered as action 0."""
    msg = tampered("action", "dp[0]", math.nan)
    msg.seq = seq
    assert ActionCommand.seq_of_rejected(msg) == answer
    assert ActionCommand.seq_of_rejected(Float64MultiArray()) == 0


def test_event_constructors_reject():
    with pytest.raises(ContractError, match=r"dp must have shape \(2,\), got shape \(3,\)"):
        ActionCommand(0, [0.0, 0.0, 0.0], 500.0, 500.0, False)
    with pytest.raises(ContractError, match="seq must be in"):
        ActionCommand(-2, [0.0, 0.0], 500.0, 500.0, False)
    with pytest.raises(ContractError, match="seq must be an integer, got 1.5"):
        ActionCommand(1.5, [0.0, 0.0], 500.0, 500.0, False)
    with pytest.raises(ContractError, match="recovery must be a bool"):
        ActionCommand(0, [0.0, 0.0], 500.0, 500.0, "yes")
    with pytest.raises(ContractError, match="stamp_ns must be in"):
        ActionCommand(0, [0.0, 0.0], 500.0, 500.0, False, 0, -1)
    with pytest.raises(ContractError, match=r"reason must be one of .*, got 'crashed'"):
        ActionResult(0, [0.0] * 4, STATE, False, False, "crashed", 0)
    with pytest.raises(ContractError, match=r"state must have shape \(12,\), got shape \(11,\)"):
        ActionResult(0, [0.0] * 4, STATE[:11], False, False, "timeout", 0)
    with pytest.raises(ContractError, match=r"minor_steps must be in \[0, 4294967295\]"):
        ActionResult(0, [0.0] * 4, STATE, False, False, "timeout", 2**32)
    with pytest.raises(ContractError, match=r"minor_action must have shape \(4,\)"):
        ReflexEvent(0, 0.4, [0.0] * 3, [0.0] * 4, 0)
    with pytest.raises(ContractError, match="version must be in"):
        CriticUpdate("/tmp/q.pt", -1)
    with pytest.raises(ContractError, match="path must not be empty"):
        CriticUpdate("", 0)
    with pytest.raises(ContractError, match="path must be a str, got 5"):
        CriticUpdate(5, 0)


def test_a_stamp_travels_as_the_headers_time():
    msg = good("critic").to_msg()
    assert msg.header.stamp == Time(sec=1_717_171_717, nanosec=123_456_789)
    assert CriticUpdate.from_msg(msg).stamp_ns == STAMP


def test_action_limits():
    limits = ActionLimits()
    assert (limits.dp_max, limits.stiffness_min, limits.stiffness_max) == (0.03, 300.0, 1000.0)
    edge = ActionCommand(0, [0.03, -0.03], 300.0, 1000.0, False)
    assert limits.check(edge) is edge
    for cmd, match in [
        (ActionCommand(0, [0.031, 0.0], 500.0, 500.0, False), r"dp_x = 0.031 m is outside \[-0.03, 0.03\]"),
        (ActionCommand(0, [0.0, -0.05], 500.0, 500.0, False), r"dp_y = -0.05 m is outside"),
        (ActionCommand(0, [0.0, 0.0], 299.9, 500.0, False), r"K1 = 299.9 N/m is outside \[300.0, 1000.0\]"),
        (ActionCommand(0, [0.0, 0.0], 500.0, 1000.5, False), r"K2 = 1000.5 N/m is outside"),
    ]:
        with pytest.raises(ContractError, match=match):
            limits.check(cmd)
    with pytest.raises(ContractError, match="stiffness_min 900.0 exceeds stiffness_max 800.0"):
        ActionLimits(stiffness_min=900.0, stiffness_max=800.0)
    with pytest.raises(ContractError, match="dp_max must be > 0, got 0.0"):
        ActionLimits(dp_max=0.0)
    with pytest.raises(ContractError, match="dp_max must be finite"):
        ActionLimits(dp_max=math.nan)


def test_the_messages_fields_are_the_documented_ones():
    assert typed.ActionCommand.get_fields_and_field_types() == {
        "header": "std_msgs/Header",
        "seq": "uint64",
        "dp": "double[2]",
        "k1": "double",
        "k2": "double",
        "recovery": "boolean",
        "segment_every": "uint32",
    }
    assert list(typed.ActionResult.get_fields_and_field_types()) == [
        "header",
        "seq",
        "executed_action",
        "state",
        "cost",
        "success",
        "reason",
        "minor_steps",
        "error",
        "segments",
    ]
    assert REASONS[:5] == ("target_reached", "timeout", "reflex", "violation", "success")
