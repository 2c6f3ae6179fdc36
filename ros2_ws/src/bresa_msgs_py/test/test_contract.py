"""The shared checks and the time stamp conversion."""

import math

import numpy as np
import pytest

from bresa_msgs_py.contract import (
    MAX_STAMP_NS,
    ContractError,
    count,
    flag,
    from_stamp,
    real,
    text,
    to_stamp,
    vector,
)


def test_contract_error_is_a_value_error():
    assert issubclass(ContractError, ValueError)


def test_vector_is_a_read_only_float64_copy():
    source = [1, 2, 3]
    v = vector("force", source, 3)
    assert v.dtype == np.float64 and not v.flags.writeable
    np.testing.assert_array_equal(v, [1.0, 2.0, 3.0])
    with pytest.raises(ValueError):
        v[0] = 5.0


@pytest.mark.parametrize(
    "value, match",
    [
        ([1.0, 2.0], r"force must have shape \(3,\), got shape \(2,\)"),
        ([[1.0, 2.0, 3.0]], r"force must have shape \(3,\)"),
        ([1.0, math.nan, 3.0], r"force must be finite, got \[1.0, nan, 3.0\]"),
        ([1.0, math.inf, 3.0], r"force must be finite"),
        (["a", "b", "c"], r"force must be 3 numbers"),
    ],
)
def test_vector_rejects(value, match):
    with pytest.raises(ContractError, match=match):
        vector("force", value, 3)


def test_vector_may_allow_nan():
    assert np.isnan(vector("effort", [math.nan] * 2, 2, finite=False)).all()


def test_scalars():
    assert real("K1", np.float32(2.5)) == 2.5 and type(real("K1", 3)) is float
    assert count("seq", 4.0) == 4 and type(count("seq", np.int64(4))) is int
    assert flag("cost", 1.0) is True and flag("cost", np.bool_(False)) is False
    for call, match in [
        (lambda: real("K1", math.nan), "K1 must be finite, got nan"),
        (lambda: real("K1", True), "K1 must be a number, got True"),
        (lambda: real("K1", "500"), "K1 must be a number"),
        (lambda: count("seq", -1), r"seq must be in \[0, "),
        (lambda: count("seq", 2.5), "seq must be an integer, got 2.5"),
        (lambda: count("seq", True), "seq must be an integer, got True"),
        (lambda: count("seq", 2**53 + 1), r"seq must be in \[0, 9007199254740992\]"),
        (lambda: flag("cost", 0.5), r"cost must be a bool \(or 0/1\), got 0.5"),
        (lambda: text("path", "", allow_empty=False), "path must not be empty"),
        (lambda: text("path", 3), "path must be a str, got 3"),
    ]:
        with pytest.raises(ContractError, match=match):
            call()


@pytest.mark.parametrize("ns", [0, 1, 999_999_999, 1_000_000_000, 1_717_171_717_123_456_789, MAX_STAMP_NS])
def test_stamp_round_trip(ns, wire):
    stamp = to_stamp(ns)
    assert stamp.sec == ns // 1_000_000_000 and stamp.nanosec == ns % 1_000_000_000
    assert from_stamp(wire(stamp)) == ns


def test_stamp_rejects():
    from builtin_interfaces.msg import Time

    with pytest.raises(ContractError, match="stamp_ns must be in"):
        to_stamp(-1)
    with pytest.raises(ContractError, match="stamp_ns must be in"):
        to_stamp(MAX_STAMP_NS + 1)
    with pytest.raises(ContractError, match="stamp.sec must be >= 0, got -3"):
        from_stamp(Time(sec=-3, nanosec=0))
    with pytest.raises(ContractError, match="stamp.nanosec must be < 1000000000, got 1000000000"):
        from_stamp(Time(sec=1, nanosec=1_000_000_000))
    with pytest.raises(ContractError, match="expected a builtin_interfaces.msg._time.Time"):
        from_stamp(1)


def test_a_rejection_of_a_huge_value_says_so_in_a_short_message():
    """A hostile message's value can be many kilobytes (a 10,000-character path); the nodes log each
    rejection, so the message is cut, saying how long it was, and survives a pickle round trip."""
    import pickle

    from bresa_interfaces.msg import CriticUpdate as CriticUpdateMsg
    from bresa_msgs_py.contract import MESSAGE_MAX, ContractError
    from bresa_msgs_py.events import CriticUpdate

    msg = CriticUpdateMsg(path="x" * 10_000, version=1)
    with pytest.raises(ContractError) as caught:
        CriticUpdate.from_msg(msg)
    text = str(caught.value)
    assert text.startswith("path must be shorter than 4096 bytes") and len(text) < MESSAGE_MAX + 32
    assert text.endswith(" characters)")
    assert str(pickle.loads(pickle.dumps(caught.value))) == text
