"""Log throttling that costs nothing while it stays quiet, for the nodes' 1 kHz fault paths.

rclpy's ``throttle_duration_sec`` looks up the caller through ``inspect`` on every call, logged or
suppressed: it can cost more than a whole control tick. A fault that repeats every tick (stale
joint states, a malformed message on every sample) asks a ``Throttle`` first and logs only when it
says so, with the number of repeats it held back.
"""

from __future__ import annotations

import time
from typing import Callable


class Throttle:
    """``throttle()`` is True at most once per ``period_s``; ``suppressed`` counts the Falses before it."""

    def __init__(self, period_s: float, clock: Callable[[], float] = time.monotonic):
        if not period_s >= 0.0:
            raise ValueError(f"period_s must be >= 0, got {period_s}")
        self.period_s, self._clock = float(period_s), clock
        self._last: float | None = None
        self._held = 0
        self.suppressed = 0
        """Repeats held back before the last True."""

    def __call__(self) -> bool:
        now = self._clock()
        if self._last is None or now - self._last >= self.period_s:
            self._last, self.suppressed, self._held = now, self._held, 0
            return True
        self._held += 1
        return False

    def note(self) -> str:
        """`` (N more since the last)`` after a True that held repeats back, else ``""``."""
        return f" ({self.suppressed} more since the last)" if self.suppressed else ""
