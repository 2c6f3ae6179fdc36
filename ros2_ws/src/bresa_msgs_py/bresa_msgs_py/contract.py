"""What every message of the contract shares: the error it raises, its field checks, and time stamps.

The checks turn a value into its stored form (a read-only float64 copy for arrays, a plain ``int``,
``float`` or ``bool`` for scalars) or raise :class:`ContractError` naming the field and the value.
Message types are imported lazily, so the dataclasses and checks work without a ROS installation.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

NS_PER_S = 1_000_000_000
MAX_EXACT_INT = 2**53
"""Integers up to here survive a round trip through float64 (a number in a float64 array)."""
MAX_STAMP_NS = (2**31 - 1) * NS_PER_S + NS_PER_S - 1
"""The last instant builtin_interfaces/Time (int32 sec, uint32 nanosec) can hold."""


MESSAGE_MAX = 500
"""Characters of a ContractError's message: a hostile message's value can be many kilobytes (a layout of a
hundred labels, a 10,000-character string), and the nodes log each rejection, some on their 1 kHz thread."""


class ContractError(ValueError):
    """A value that breaks the message contract; the message names the field and the value (cut to
    ``MESSAGE_MAX`` characters, saying how long it was)."""

    def __init__(self, message: object = "") -> None:
        text = str(message)
        if len(text) > MESSAGE_MAX + 32:  # (a message cut once stays as it is: a pickled one's round trip)
            text = f"{text[:MESSAGE_MAX]}... ({len(text)} characters)"
        super().__init__(text)


def _plain(value: Any) -> Any:
    """A numpy scalar as the Python number it holds, so that messages read ``0.5``, not ``np.float64(0.5)``."""
    return value.item() if isinstance(value, np.generic) else value


def vector(name: str, value: Any, size: int, finite: bool = True) -> np.ndarray:
    """``value`` as a read-only float64 array of shape (size,), finite unless ``finite`` is False."""
    try:
        array = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ContractError(f"{name} must be {size} numbers, got {value!r}") from exc
    if array.shape != (size,):
        raise ContractError(f"{name} must have shape ({size},), got shape {array.shape}: {value!r}")
    if finite and not np.isfinite(array).all():
        raise ContractError(f"{name} must be finite, got {array.tolist()}")
    array.setflags(write=False)
    return array


def real(name: str, value: Any) -> float:
    """``value`` as a finite float."""
    value = _plain(value)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ContractError(f"{name} must be a number, got {value!r}")
    number = float(value)
    if not math.isfinite(number):
        raise ContractError(f"{name} must be finite, got {number}")
    return number


def count(name: str, value: Any, upper: int = MAX_EXACT_INT) -> int:
    """``value`` as an int in [0, upper]; integral floats (from a float64 array) are accepted."""
    value = _plain(value)
    if isinstance(value, float) and math.isfinite(value) and value.is_integer():
        value = int(value)
    if isinstance(value, bool) or not isinstance(value, int):
        raise ContractError(f"{name} must be an integer, got {value!r}")
    if not 0 <= value <= upper:
        raise ContractError(f"{name} must be in [0, {upper}], got {value}")
    return int(value)


def flag(name: str, value: Any) -> bool:
    """``value`` as a bool; 0.0 and 1.0 (from a float64 array) are accepted."""
    value = _plain(value)
    if isinstance(value, bool):
        return value
    if isinstance(value, (int, float)) and value in (0, 1):
        return bool(value)
    raise ContractError(f"{name} must be a bool (or 0/1), got {value!r}")


def text(name: str, value: Any, allow_empty: bool = True) -> str:
    """``value`` as a str, non-empty unless ``allow_empty``."""
    if not isinstance(value, str):
        raise ContractError(f"{name} must be a str, got {value!r}")
    if not allow_empty and not value:
        raise ContractError(f"{name} must not be empty")
    return value


def require_type(msg: Any, expected: type) -> None:
    """Raise ContractError unless ``msg`` is an ``expected`` message."""
    if not isinstance(msg, expected):
        raise ContractError(f"expected a {expected.__module__}.{expected.__name__}, got {type(msg).__name__}")


def to_stamp(ns: int):
    """Nanoseconds since the clock's epoch as a builtin_interfaces/Time."""
    from builtin_interfaces.msg import Time

    ns = count("stamp_ns", ns, MAX_STAMP_NS)
    sec, nanosec = divmod(ns, NS_PER_S)
    return Time(sec=sec, nanosec=nanosec)


def from_stamp(msg) -> int:
    """A builtin_interfaces/Time as nanoseconds; negative times and nanosec >= 1e9 are rejected."""
    from builtin_interfaces.msg import Time

    require_type(msg, Time)
    if msg.sec < 0:
        raise ContractError(f"stamp.sec must be >= 0, got {msg.sec}")
    if msg.nanosec >= NS_PER_S:
        raise ContractError(f"stamp.nanosec must be < {NS_PER_S}, got {msg.nanosec}")
    return msg.sec * NS_PER_S + msg.nanosec


class Record:
    """Base of the contract's frozen dataclasses: equality compares arrays by value (NaN equals NaN)."""

    def __eq__(self, other: object) -> bool:
        if type(other) is not type(self):
            return NotImplemented
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            a, b = getattr(self, f.name), getattr(other, f.name)
            if isinstance(a, np.ndarray):
                if not np.array_equal(a, b, equal_nan=True):
                    return False
            elif a != b:
                return False
        return True

    __hash__ = None  # type: ignore[assignment]  # holds arrays
