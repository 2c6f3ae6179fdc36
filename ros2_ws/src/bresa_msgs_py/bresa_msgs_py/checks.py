"""Checks of configuration values shared by every package's frozen dataclasses (one wording)."""

from __future__ import annotations

import math
from typing import Any


def require_positive(prefix: str, obj: Any, *names: str, error: type[ValueError] = ValueError) -> None:
    """``error`` naming the first of ``obj``'s fields ``names`` that is not a finite number > 0, as
    ``{prefix}{name} must be finite and > 0, got {value!r}``."""
    for name in names:
        value = getattr(obj, name)
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise error(f"{prefix}{name} must be finite and > 0, got {value!r}")
