"""A node's parameters as one table: each one's name, default, description, range and whether it is read-only.

A node declares its table's rows (``bresa_msgs_py.parameters.declare``: each with the rcl_interfaces
ParameterDescriptor that ``ros2 param describe`` shows) and checks each value it is given against the same row
(``ParameterSpec.check``) at start-up, so that the range a user reads and the range the node enforces are one.
Rules that involve other parameters (``stiffness_min <= stiffness_max``) or a length stay with the component
that holds them and are stated in words (``constraints``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Iterable


@dataclass(frozen=True)
class ParameterSpec:
    """One row of a node's parameter table."""

    name: str
    default: Any
    """The value when none is given; its type is the parameter's (a double's value needs a decimal point)."""
    description: str
    """What the parameter does, in one or two sentences (``ros2 param describe``)."""
    low: float | None = None
    """The least value of a number (included, unless ``low_open``); None: no lower bound."""
    high: float | None = None
    """The largest value of a number (included); None: no upper bound."""
    low_open: bool = False
    """The value must be greater than ``low``. A ROS range includes its ends, so the descriptor says this in
    ``additional_constraints``."""
    unit: str = ""
    """The unit of a number (``s``, ``N``, ``m/s``), in the range's wording."""
    choices: tuple[str, ...] = ()
    """The values a string may take (empty: any)."""
    constraints: str = ""
    """Rules checked elsewhere, in words (another parameter, a list's length)."""
    read_only: bool = True
    """A change after start-up is refused: every node here reads its parameters once, at start-up."""

    def __post_init__(self) -> None:
        if not self.description:
            raise ValueError(f"parameter {self.name} has no description")
        bounded = self.low is not None or self.high is not None
        if bounded and (isinstance(self.default, bool) or not isinstance(self.default, (int, float))):
            raise ValueError(f"parameter {self.name}: a range needs a number, got the default {self.default!r}")
        if self.choices and self.default not in self.choices:
            raise ValueError(f"parameter {self.name}: the default {self.default!r} is not one of {self.choices}")
        if self.low_open and self.low is None:
            raise ValueError(f"parameter {self.name}: low_open needs a low bound")

    @property
    def is_float(self) -> bool:
        return isinstance(self.default, float)

    @property
    def is_int(self) -> bool:
        return isinstance(self.default, int) and not isinstance(self.default, bool)

    def rule(self) -> str:
        """The range in words (``in [0, 1]``, ``>= 0 s``, ``in (0, 1] s``); "" without one."""
        unit = f" {self.unit}" if self.unit else ""
        if self.low is not None and self.high is not None:
            return f"in {'(' if self.low_open else '['}{self.low:g}, {self.high:g}]{unit}"
        if self.low is not None:
            return f"{'>' if self.low_open else '>='} {self.low:g}{unit}"
        if self.high is not None:
            return f"<= {self.high:g}{unit}"
        return ""

    def additional_constraints(self) -> str:
        """What a ROS range cannot say: an open bound, the choices, the rules held elsewhere."""
        parts = []
        if self.low_open:
            parts.append(f"{self.rule()}, finite")
        if self.choices:
            parts.append(f"one of: {', '.join(self.choices)}")
        if self.constraints:
            parts.append(self.constraints)
        return "; ".join(parts)

    def check(self, value: Any) -> Any:
        """``value`` if it keeps this row's range and choices; otherwise ValueError naming the parameter, as
        ``{name} must be in [0, 1], got 1.5``, ``{name} must be finite and >= 0 s, got -1.0``."""
        if self.choices and value not in self.choices:
            raise ValueError(f"{self.name} must be one of {', '.join(self.choices)}, got {value!r}")
        if not (self.is_float or self.is_int) or isinstance(value, bool):
            return value
        if self.is_float and not math.isfinite(value):
            ok = False
        else:
            ok = self.low is None or (value > self.low if self.low_open else value >= self.low)
            ok = ok and (self.high is None or value <= self.high)
        if ok:
            return value
        if not self.rule():
            raise ValueError(f"{self.name} must be a finite number, got {value}")
        two_sided = self.low is not None and self.high is not None
        finite = "finite and " if self.is_float and not two_sided else ""
        raise ValueError(f"{self.name} must be {finite}{self.rule()}, got {value}")


def parameter_table(*rows: ParameterSpec) -> dict[str, ParameterSpec]:
    """``{name: row}`` in the rows' order; ValueError on a name given twice."""
    table: dict[str, ParameterSpec] = {}
    for row in rows:
        if row.name in table:
            raise ValueError(f"parameter {row.name} is in the table twice")
        table[row.name] = row
    return table


def defaults(table: dict[str, ParameterSpec] | Iterable[ParameterSpec]) -> dict[str, Any]:
    """``{name: default}`` of a table's rows."""
    rows = table.values() if isinstance(table, dict) else table
    return {row.name: row.default for row in rows}
