"""Hostile messages of any ROS message type, built from its rosidl introspection (``SLOT_TYPES``): every field
of the message, nested ones and their sequences included, holds a hostile value of its type. Pure: the
message classes come from the caller (``bresa_agent.faults.hostile_node`` publishes them).

A variant names one kind of harm, applied to every field at once: NaN, +inf, -inf or huge reals (the
integers at their most or least), empty or oversized sequences, 10,000-character strings. No variant leaves
a field as a valid value would be, so that a node that takes one of these messages has taken harm. A
message stays under ~150 kB (``TEXT_IN_SEQUENCE``, ``NESTED_MAX``)."""

from __future__ import annotations

import importlib
import math
from dataclasses import dataclass
from typing import Any

from rosidl_parser import definition as idl

LONG_TEXT = "Ω/../" * 2000
"""10,000 characters, non-ASCII and path-like (the critic topic's strings are file paths)."""
INT_RANGES = {
    "int8": (-(2**7), 2**7 - 1),
    "uint8": (0, 2**8 - 1),
    "int16": (-(2**15), 2**15 - 1),
    "uint16": (0, 2**16 - 1),
    "int32": (-(2**31), 2**31 - 1),
    "uint32": (0, 2**32 - 1),
    "int64": (-(2**63), 2**63 - 1),
    "uint64": (0, 2**64 - 1),
    "short": (-(2**15), 2**15 - 1),
    "unsigned short": (0, 2**16 - 1),
    "long": (-(2**31), 2**31 - 1),
    "unsigned long": (0, 2**32 - 1),
    "long long": (-(2**63), 2**63 - 1),
    "unsigned long long": (0, 2**64 - 1),
}
FLOAT32_MAX = 3.4028234663852886e38


@dataclass(frozen=True)
class Variant:
    """One kind of harm: the value of every real, integer and string field, and every sequence's length."""

    name: str
    real: float
    integer: str
    """``max`` or ``min``: the integer type's largest or smallest value."""
    text: str
    length: int


VARIANTS = (
    Variant("nan", math.nan, "max", LONG_TEXT, 100),
    Variant("inf", math.inf, "min", LONG_TEXT, 1),
    Variant("-inf", -math.inf, "max", "", 7),
    Variant("huge", 1e308, "min", LONG_TEXT, 7),
    Variant("empty", math.nan, "max", "", 0),
    Variant("oversized", -1e308, "max", LONG_TEXT, 1000),
)
"""Seven is the arm's joint count: a hostile value in a sequence of the right length too."""
NESTED_MAX = 100
"""Sequences of messages get at most this many (each a hostile message itself)."""
TEXT_IN_SEQUENCE = 100
"""Characters of each string of a sequence (a joint state's names): a message stays under ~150 kB, hostile by
its values, not a load test of the DDS layer."""


def message_class(t: idl.NamespacedType):
    """The Python class of a nested message type (``std_msgs/msg/Header``)."""
    return getattr(importlib.import_module(".".join(t.namespaces)), t.name)


def _basic(typename: str, v: Variant) -> Any:
    if typename in idl.FLOATING_POINT_TYPES:
        if typename == "float" and math.isfinite(v.real):  # (float32: its largest, not an overflow)
            return math.copysign(FLOAT32_MAX, v.real)
        return v.real
    if typename == "boolean":
        return v.integer == "max"
    if typename in ("octet", "byte"):
        return b"\xff" if v.integer == "max" else b"\x00"
    if typename in ("char", "wchar"):
        return "\x7f" if v.integer == "max" else "\x00"
    lo, hi = INT_RANGES[typename]
    return hi if v.integer == "max" else lo


def value(t: idl.AbstractType, v: Variant, in_sequence: bool = False) -> Any:
    """The hostile value of type ``t`` (``in_sequence``: an element of a sequence)."""
    if isinstance(t, idl.BasicType):
        return _basic(t.typename, v)
    if isinstance(t, idl.AbstractGenericString):
        text = v.text[:TEXT_IN_SEQUENCE] if in_sequence else v.text
        bound = getattr(t, "maximum_size", None)
        return text[:bound] if bound else text
    if isinstance(t, idl.NamespacedType):
        return hostile(message_class(t), v, in_sequence)
    if isinstance(t, idl.Array):
        return [value(t.value_type, v, in_sequence=True) for _ in range(t.size)]
    if isinstance(t, idl.AbstractSequence):
        n = v.length
        if isinstance(t, idl.BoundedSequence):
            n = min(n, t.maximum_size)
        if isinstance(t.value_type, idl.NamespacedType):
            n = min(n, NESTED_MAX)
        return [value(t.value_type, v, in_sequence=True) for _ in range(n)]
    raise TypeError(f"no hostile value for the rosidl type {type(t).__name__}")


def fields(msg_type) -> list[tuple[str, idl.AbstractType]]:
    """(name, rosidl type) of each field of ``msg_type``, in order."""
    return list(zip(msg_type.get_fields_and_field_types(), msg_type.SLOT_TYPES))


def hostile(msg_type, v: Variant, in_sequence: bool = False):
    """A ``msg_type`` message with every field hostile as ``v`` says (``in_sequence``: an element of a
    sequence, whose strings are short)."""
    msg = msg_type()
    for name, t in fields(msg_type):
        setattr(msg, name, value(t, v, in_sequence))
    return msg


def leaf_count(msg_type) -> int:
    """How many fields ``msg_type`` has, nested ones counted by their own fields."""
    return sum(leaf_count(message_class(t)) if isinstance(t, idl.NamespacedType) else 1 for _, t in fields(msg_type))
