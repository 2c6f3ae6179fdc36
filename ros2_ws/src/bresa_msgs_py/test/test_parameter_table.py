"""A parameter table's row: the check a node runs at start-up and the ParameterDescriptor it declares come from
the same bounds (pure: the descriptor is a message, no node)."""

import math

import pytest

from bresa_msgs_py.parameter_table import ParameterSpec, parameter_table
from bresa_msgs_py.parameters import INT64_MAX, descriptor
from bresa_msgs_py.realtime import check_priority, thread_priority_spec


@pytest.mark.parametrize(
    "row, value, says",
    [
        (ParameterSpec("eps_safe", 0.45, "d", low=0.0, high=1.0), 1.5, "eps_safe must be in [0, 1], got 1.5"),
        (ParameterSpec("eps_safe", 0.45, "d", low=0.0, high=1.0), math.nan, "eps_safe must be in [0, 1], got nan"),
        (ParameterSpec("age", 0.01, "d", low=0.0, unit="s"), -1.0, "age must be finite and >= 0 s, got -1.0"),
        (ParameterSpec("age", 0.01, "d", low=0.0, unit="s"), math.inf, "age must be finite and >= 0 s, got inf"),
        (ParameterSpec("f", 30.0, "d", low=0.0, low_open=True, unit="N"), 0.0, "f must be finite and > 0 N, got 0.0"),
        (ParameterSpec("t", 0.005, "d", low=0.0, low_open=True, high=1.0, unit="s"), 0.0, "t must be in (0, 1] s"),
        (ParameterSpec("n", 100, "d", low=1), 0, "n must be >= 1, got 0"),
        (ParameterSpec("z", 0.11, "d"), math.nan, "z must be a finite number, got nan"),
        (ParameterSpec("mode", "a", "d", choices=("a", "b")), "c", "mode must be one of a, b, got 'c'"),
    ],
)
def test_a_value_outside_its_row_is_refused_naming_the_parameter_and_the_range(row, value, says):
    with pytest.raises(ValueError, match="^" + says.replace("[", r"\[").replace("(", r"\(")):
        row.check(value)


def test_the_bounds_are_kept_as_written_and_the_ends_as_the_row_says():
    closed = ParameterSpec("eps_safe", 0.45, "d", low=0.0, high=1.0)
    assert closed.check(0.0) == 0.0 and closed.check(1.0) == 1.0
    assert ParameterSpec("f", 30.0, "d", low=0.0, low_open=True).check(1e-12) == 1e-12
    assert ParameterSpec("z", 0.11, "d").check(-5.0) == -5.0  # no range: any finite number
    assert ParameterSpec("flag", True, "d").check(False) is False
    assert ParameterSpec("names", ["a"], "d", constraints="7 names").check(["a", "b"]) == ["a", "b"]  # (elsewhere)


def test_the_descriptor_holds_the_rows_range_and_says_what_a_ros_range_cannot():
    d = descriptor(ParameterSpec("eps_safe", 0.45, "The threshold.", low=0.0, high=1.0))
    assert d.description == "The threshold." and d.read_only and not d.dynamic_typing
    (r,) = d.floating_point_range
    assert (r.from_value, r.to_value, r.step) == (0.0, 1.0, 0.0) and not d.integer_range
    assert d.additional_constraints == ""  # the range says it all
    half = descriptor(ParameterSpec("age", 0.01, "d", low=0.0, unit="s"))
    assert half.floating_point_range[0].from_value == 0.0 and half.floating_point_range[0].to_value == math.inf
    # an open bound: a ROS range includes its ends, so the rule is in words (with the range where it has two)
    open_low = descriptor(ParameterSpec("f", 30.0, "d", low=0.0, low_open=True, unit="N"))
    assert not open_low.floating_point_range and open_low.additional_constraints == "> 0 N, finite"
    both = descriptor(ParameterSpec("t", 0.005, "d", low=0.0, low_open=True, high=1.0, unit="s", constraints="x"))
    assert (both.floating_point_range[0].from_value, both.floating_point_range[0].to_value) == (0.0, 1.0)
    assert both.additional_constraints == "in (0, 1] s, finite; x"
    n = descriptor(ParameterSpec("n", 100, "d", low=1))
    assert (n.integer_range[0].from_value, n.integer_range[0].to_value) == (1, INT64_MAX) and not n.floating_point_range
    mode = descriptor(ParameterSpec("mode", "a", "d", choices=("a", "b")))
    assert mode.additional_constraints == "one of: a, b" and not mode.floating_point_range and not mode.integer_range


def test_thread_priority_row_accepts_what_check_priority_accepts():
    row = thread_priority_spec("the test's thread")
    for value in range(-2, 102):
        try:
            check_priority(value)
            accepted = True
        except ValueError:
            accepted = False
        try:
            row.check(value)
            assert accepted, value
        except ValueError:
            assert not accepted, value
    (r,) = descriptor(row).integer_range
    assert (r.from_value, r.to_value) == (0, 99)


@pytest.mark.parametrize(
    "kw, says",
    [
        (dict(name="a", default=1.0, description=""), "has no description"),
        (dict(name="a", default="x", description="d", low=0.0), "a range needs a number"),
        (dict(name="a", default="x", description="d", choices=("y",)), "is not one of"),
        (dict(name="a", default=1.0, description="d", low_open=True), "low_open needs a low bound"),
    ],
)
def test_a_malformed_row_is_refused_when_the_table_is_written(kw, says):
    with pytest.raises(ValueError, match=says):
        ParameterSpec(**kw)


def test_a_table_names_each_parameter_once():
    with pytest.raises(ValueError, match="parameter a is in the table twice"):
        parameter_table(ParameterSpec("a", 1, "d"), ParameterSpec("a", 2, "d"))
