"""Values read from YAML, for the agent's config and the graph's launch arguments alike (no imports beyond
the standard library: the graph's launcher does not load MuJoCo or torch).

``as_number``: PyYAML (YAML 1.1) takes ``1e-3`` and ``1e12`` for strings, its floats needing a dot and a
signed exponent (``1.0e-3``, ``1.0e+12``); YAML 1.2 and Python read them as numbers, and so does a user
who writes them. ``dotted``: a nested mapping by dotted names (``agent.gamma_safe``, ``topics.wrench``)."""

from __future__ import annotations

import re
from decimal import Decimal
from typing import Any, Mapping

EXPONENT_FORM = re.compile(r"[-+]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)[eE][-+]?[0-9]+")
"""A number in exponent form, ASCII digits only (``float`` also takes other scripts' digits)."""


def as_number(value: Any, integer: bool = False) -> Any:
    """``value`` as a float when it is a string in exponent form (``integer``: an int when it is one,
    exactly, e.g. ``2e5`` -> 200000; a float beyond 1e400, which is inf), else unchanged."""
    if not (isinstance(value, str) and EXPONENT_FORM.fullmatch(value.strip())):
        return value
    if integer:
        exact = Decimal(value.strip())
        # (not beyond: int(Decimal("1e99999999")) runs for minutes)
        if abs(exact.adjusted()) <= 400 and exact == exact.to_integral_value():
            return int(exact)
    return float(value)


def as_numbers(value: Any) -> Any:
    """``as_number`` of a YAML value and of every item of its lists and mappings, as floats (YAML 1.2
    reads ``2e2`` as the float 200.0)."""
    if isinstance(value, list):
        return [as_numbers(v) for v in value]
    if isinstance(value, dict):
        return {k: as_numbers(v) for k, v in value.items()}
    return as_number(value)


def dotted(mapping: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """A nested mapping's values by dotted name (``agent.gamma_safe``, ``topics.wrench``)."""
    out: dict[str, Any] = {}
    for key, value in mapping.items():
        out.update(dotted(value, f"{prefix}{key}.") if isinstance(value, dict) else {f"{prefix}{key}": value})
    return out


def has_dotted(node: Any, key: str) -> bool:
    """Whether a nested mapping holds the dotted ``key`` (``agent.sac_update``), whatever its value."""
    for part in key.split("."):
        if not isinstance(node, Mapping) or part not in node:
            return False
        node = node[part]
    return True
