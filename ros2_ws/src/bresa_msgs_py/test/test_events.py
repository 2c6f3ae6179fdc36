"""ActionCommand, ReflexEvent, ActionResult and CriticUpdate through their ROS messages and the wire."""

import math

import numpy as np
import pytest
from std_msgs.msg import Float64MultiArray, String

from bresa_msgs_py.contract import ContractError
from bresa_msgs_py.events import (
    ACTION_FIELDS,
    REASONS,
    REFLEX_FIELDS,
    RESULT_FIELDS,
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


def labels(msg):
    return [(d.label, d.size) for d in msg.layout.dim]


def test_action_command_round_trip(wire):
    cmd = ActionCommand(41, [0.012, -0.025], 450.5, 999.0, True, 25)
    msg = cmd.to_msg()
    assert labels(msg) == [("seq", 1), ("dp", 2), ("K1", 1), ("K2", 1), ("recovery", 1), ("segment_every", 1)]
    assert list(msg.data) == [41.0, 0.012, -0.025, 450.5, 999.0, 1.0, 25.0]
    for back in (ActionCommand.from_msg(msg), ActionCommand.from_msg(wire(msg))):
        assert back == cmd
        assert (back.seq, back.K1, back.K2, back.recovery, back.segment_every) == (41, 450.5, 999.0, True, 25)
        assert type(back.seq) is int and type(back.recovery) is bool and type(back.segment_every) is int
        np.testing.assert_array_equal(back.dp, [0.012, -0.025])
    np.testing.assert_array_equal(cmd.action, [0.012, -0.025, 450.5, 999.0])
    assert ActionCommand(1, [0.0, 0.0], 500.0, 500.0, False).segment_every == 0
    assert cmd != ActionCommand(41, [0.012, -0.025], 450.5, 999.0, False)


def test_reflex_event_round_trip(wire):
    event = ReflexEvent(7, 0.83, [0.001, 0.002, 500.0, 600.0], [0.004, -0.001, 500.0, 600.0], 1_717_171_717_123_456_789)
    msg = event.to_msg()
    assert labels(msg) == list(REFLEX_FIELDS)
    assert list(msg.data[-2:]) == [1_717_171_717.0, 123_456_789.0]
    for back in (ReflexEvent.from_msg(msg), ReflexEvent.from_msg(wire(msg))):
        assert back == event
        assert back.stamp_ns == 1_717_171_717_123_456_789 and back.risk == 0.83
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
    )
    msg = result.to_msg()
    assert labels(msg)[:-1] == [*RESULT_FIELDS, ("segments", 0)]
    assert msg.layout.dim[-1].label == "error:" + result.error and msg.layout.dim[-1].size == 0
    assert msg.data[21 - 2] == REASONS.index(reason)
    for back in (ActionResult.from_msg(msg), ActionResult.from_msg(wire(msg))):
        assert back == result
        assert (back.seq, back.reason, back.minor_steps, back.error) == (2**40, reason, 17, result.error)
        assert back.done == (reason in ("violation", "success"))
        np.testing.assert_array_equal(back.state, STATE)
        np.testing.assert_array_equal(back.executed_action, [0.01, 0.0, 300.0, 1000.0])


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
    assert labels(msg)[-2] == ("segments", 2 * SEGMENT_WIDTH)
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
    msg.layout.dim[-2].size = SEGMENT_WIDTH + 1  # not a whole number of rows
    with pytest.raises(ContractError, match="ActionResult layout must be"):
        ActionResult.from_msg(msg)


def test_action_result_takes_a_str_enum_reason():
    import enum

    class EndReason(str, enum.Enum):  # the shape of bresa_controller's EndReason
        REFLEX = "reflex"

    result = ActionResult(0, [0.0] * 4, STATE, False, False, EndReason.REFLEX, 0)
    assert type(result.reason) is str and result.reason == "reflex"
    assert result.to_msg().data[19] == REASONS.index("reflex") == 2


def test_critic_update_round_trip(wire):
    update = CriticUpdate("/tmp/run/q_risk_000012.pt", 12)
    msg = update.to_msg()
    assert isinstance(msg, String) and '"version": 12' in msg.data
    assert CriticUpdate.from_msg(msg) == update == CriticUpdate.from_msg(wire(msg))


def good(kind):
    return {
        "action": ActionCommand(1, [0.0, 0.0], 500.0, 500.0, False),
        "reflex": ReflexEvent(1, 0.5, [0.0] * 4, [0.0] * 4, 10),
        "result": ActionResult(1, [0.0] * 4, STATE, False, False, "timeout", 3),
    }[kind]


def tampered(kind, index=None, value=None, dims=None):
    msg = good(kind).to_msg()
    if index is not None:
        data = list(msg.data)
        data[index] = value
        msg.data = data
    if dims is not None:
        msg.layout.dim = dims(list(msg.layout.dim))
    return msg


DECODE = {"action": ActionCommand.from_msg, "reflex": ReflexEvent.from_msg, "result": ActionResult.from_msg}


@pytest.mark.parametrize(
    "kind, msg, match",
    [
        ("action", tampered("action", 1, math.nan), r"dp must be finite, got \[nan, 0.0\]"),
        ("action", tampered("action", 3, math.inf), "K1 must be finite, got inf"),
        ("action", tampered("action", 0, -1.0), r"seq must be in \[0, "),
        ("action", tampered("action", 0, 1.5), "seq must be an integer, got 1.5"),
        ("action", tampered("action", 5, 0.5), r"recovery must be a bool \(or 0/1\), got 0.5"),
        ("action", good("reflex").to_msg(), r"ActionCommand layout must be \[\('seq', 1\), \('dp', 2\)"),
        ("action", tampered("action", dims=lambda d: d[:-1]), "ActionCommand layout must be"),
        ("action", Float64MultiArray(data=[1.0, 0.0, 0.0, 500.0, 500.0, 0.0]), "ActionCommand layout must be"),
        ("action", String(data="{}"), "expected a std_msgs.msg._float64_multi_array.Float64MultiArray"),
        ("reflex", tampered("reflex", 1, math.nan), "risk must be finite, got nan"),
        ("reflex", tampered("reflex", 2, math.inf), r"minor_action must be finite"),
        ("reflex", tampered("reflex", 9, math.nan), r"executed_action must be finite"),
        ("reflex", tampered("reflex", 11, 1e9), r"stamp.nanosec must be in \[0, 999999999\]"),
        ("result", tampered("result", 19, 7.0), r"reason must be in \[0, 6\], got 7"),
        ("result", tampered("result", 19, -1.0), r"reason must be in \[0, 6\], got -1"),
        ("result", tampered("result", 8, math.nan), r"state must be finite"),
        ("result", tampered("result", 17, 2.0), r"cost must be a bool \(or 0/1\), got 2.0"),
        ("result", tampered("result", 20, 0.5), "minor_steps must be an integer, got 0.5"),
        ("result", tampered("result", dims=lambda d: d[:-1]), r"ActionResult layout must be .*\(\+1 labels\)"),
        (
            "result",
            tampered("result", dims=lambda d: [*d[:-1], type(d[0])(label="oops")]),
            "ActionResult's last dim must be a zero-size 'error:' label, got 'oops'",
        ),
    ],
)
def test_event_rejects(kind, msg, match):
    with pytest.raises(ContractError, match=match):
        DECODE[kind](msg)


def test_event_rejects_bad_data_length_and_offset():
    msg = good("action").to_msg()
    msg.data = list(msg.data) + [0.0]
    with pytest.raises(ContractError, match="ActionCommand data must have 7 values, got 8"):
        ActionCommand.from_msg(msg)
    msg = good("action").to_msg()
    msg.layout.data_offset = 1
    with pytest.raises(ContractError, match="ActionCommand layout.data_offset must be 0, got 1"):
        ActionCommand.from_msg(msg)


@pytest.mark.parametrize("first, seq", [(7.0, 7), (1e17, 0), (-1.0, 0), (float("nan"), 0), (2.5, 0), (None, 0)])
def test_a_rejected_action_is_answered_with_its_seq_when_that_is_valid_else_0(first, seq):
    """The controller answers a rejected action with ``seq_of_rejected``: it never raises (a seq of 1e17
    once made the answer itself raise and the controller exit)."""
    msg = good("action").to_msg()
    msg.data = [] if first is None else [first, *list(msg.data)[1:]]
    assert ActionCommand.seq_of_rejected(msg) == seq


def test_event_constructors_reject():
    with pytest.raises(ContractError, match=r"dp must have shape \(2,\), got shape \(3,\)"):
        ActionCommand(0, [0.0, 0.0, 0.0], 500.0, 500.0, False)
    with pytest.raises(ContractError, match="seq must be in"):
        ActionCommand(-2, [0.0, 0.0], 500.0, 500.0, False)
    with pytest.raises(ContractError, match="recovery must be a bool"):
        ActionCommand(0, [0.0, 0.0], 500.0, 500.0, "yes")
    with pytest.raises(ContractError, match=r"reason must be one of .*, got 'crashed'"):
        ActionResult(0, [0.0] * 4, STATE, False, False, "crashed", 0)
    with pytest.raises(ContractError, match=r"state must have shape \(12,\), got shape \(11,\)"):
        ActionResult(0, [0.0] * 4, STATE[:11], False, False, "timeout", 0)
    with pytest.raises(ContractError, match=r"minor_action must have shape \(4,\)"):
        ReflexEvent(0, 0.4, [0.0] * 3, [0.0] * 4, 0)
    with pytest.raises(ContractError, match="version must be in"):
        CriticUpdate("/tmp/q.pt", -1)
    with pytest.raises(ContractError, match="path must not be empty"):
        CriticUpdate("", 0)


@pytest.mark.parametrize(
    "data, match",
    [
        ("not json", "CriticUpdate data must be JSON, got 'not json'"),
        ('{"path": "/q.pt"}', "must be an object with keys path and version"),
        ('{"path": "/q.pt", "version": 1, "extra": 2}', "must be an object with keys path and version"),
        ("[1, 2]", "must be an object with keys path and version"),
        ('{"path": "/q.pt", "version": 1.0}', "version must be an integer, got 1.0"),
        ('{"path": "/q.pt", "version": true}', "version must be an integer, got True"),
        ('{"path": 5, "version": 1}', "path must be a str, got 5"),
        ("[" * 100_000, r"CriticUpdate data must be JSON, got '\[\[\["),  # too deep for json: RecursionError
    ],
)
def test_critic_update_rejects(data, match):
    with pytest.raises(ContractError, match=match):
        CriticUpdate.from_msg(String(data=data))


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


def test_field_orders_are_the_documented_ones():
    assert ACTION_FIELDS == (("seq", 1), ("dp", 2), ("K1", 1), ("K2", 1), ("recovery", 1), ("segment_every", 1))
    assert RESULT_FIELDS == (
        ("seq", 1),
        ("executed_action", 4),
        ("state", 12),
        ("cost", 1),
        ("success", 1),
        ("reason", 1),
        ("minor_steps", 1),
    )
    assert REASONS[:5] == ("target_reached", "timeout", "reflex", "violation", "success")
