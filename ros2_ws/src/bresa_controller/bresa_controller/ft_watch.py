"""Is the F/T reading there? Joint states counted between wrenches, without ROS.

The constraint (|F| > 30 N) and Q_risk read the F/T sensor: a sensor whose driver stopped publishing
would leave them a frozen force. The watch counts joint states since the last wrench: in messages, not
by stamps (the sensor's driver may stamp on another clock, and lockstep runs sim time). More than
``max_ticks`` of them and the reading counts as lost (``max_ticks`` 0: never). It also counts the ticks
that ran on a wrench older than the one before their state (the sim publishes one with each state), which
``bresa bench graph`` reports.
"""

from __future__ import annotations

import time
from typing import Callable

NO_WRENCH_YET = 10**9
"""``gap`` before the first wrench (any count of joint states since one is below it)."""

FIRST_WRENCH_WAIT_S = 2.0
"""How long a homing or tare asked for before the first wrench waits for it (``wait_first``)."""


class WrenchWatch:
    def __init__(self, max_ticks: int = 0) -> None:
        if max_ticks < 0:
            raise ValueError(f"max_ticks must be >= 0 (0: no check), got {max_ticks}")
        self.max_ticks = max_ticks
        self.gap = NO_WRENCH_YET
        """Joint states since the last wrench (``NO_WRENCH_YET`` before the first)."""
        self.stale_ticks = 0
        """States whose tick read a wrench older than the one before them, after the first wrench."""
        self.max_gap = 0
        """The most joint states in a row without a wrench, after the first wrench."""

    def wrench(self) -> None:
        """A wrench has arrived."""
        self.gap = 0

    def state(self) -> None:
        """A joint state has arrived (its tick follows)."""
        self.gap += 1
        if 1 < self.gap < NO_WRENCH_YET:
            self.stale_ticks += 1
            self.max_gap = max(self.max_gap, self.gap)

    @property
    def fresh(self) -> bool:
        """A wrench came since the state before this one (a new reading for this tick)."""
        return self.gap == 1

    @property
    def lost(self) -> bool:
        return 0 < self.max_ticks < self.gap

    def wait_first(self, timeout_s: float = FIRST_WRENCH_WAIT_S, ok: Callable[[], bool] = lambda: True) -> bool:
        """From another thread than the one counting: up to ``timeout_s`` (while ``ok()``) until the first
        wrench has come, when the check is on. A homing asked for at start-up can come before the sensor's
        topic is matched (DDS discovers it apart from the joint states'): without the wait it failed at
        once. True once a wrench has come or with the check off; False if none came in time."""
        deadline = time.monotonic() + timeout_s
        while self.max_ticks > 0 and self.gap >= NO_WRENCH_YET:
            if not ok() or time.monotonic() > deadline:
                return False
            time.sleep(0.01)
        return True

    def why(self, dt: float, topic: str) -> str:
        """What is missing, for a log line or a rejected action (``dt``: the states' period)."""
        gap = (
            "no F/T wrench yet"
            if self.gap >= NO_WRENCH_YET
            else f"no F/T wrench for {self.gap * dt * 1e3:.0f} ms of joint states"
        )
        return f"{gap} (is the sensor's driver publishing {topic}?)"
