"""A break in the joint-state stream: the sim or the robot's driver stopped and came back, without ROS.

Through a break the controller sends nothing (it torques on each state), and a state that arrives older
than ``max_state_age`` gets zero torque. But when states come again, the action that ran before the
break and the pose held before it belong to the robot as it was: a restarted sim starts at home, a
driver restarted by hand may find the arm moved. Carrying on would drive the arm back to the old target
and report the action as if nothing had happened. So a state stamped more than ``max_gap`` after the one
before it, or before it (a restarted sim's clock in lockstep starts again at zero), is a break: the
controller ends its actions with an error and re-holds at that state.

Stamps, not arrival times: in lockstep the stamps are sim time, which the sim advances only by stepping,
so a slow machine makes no break there; in real time they are the publisher's wall clock.
"""

from __future__ import annotations

import math


class StateGap:
    def __init__(self, max_gap: float) -> None:
        if not (math.isfinite(max_gap) and max_gap >= 0):
            raise ValueError(f"max_state_gap must be >= 0 s (0: no check), got {max_gap}")
        self.max_gap = max_gap
        self.last_ns: int | None = None
        self.breaks = 0

    def check(self, stamp_ns: int) -> str | None:
        """This state's stamp follows the last one's: None, or why the stream broke before it."""
        last, self.last_ns = self.last_ns, stamp_ns
        if last is None or self.max_gap == 0:
            return None
        if stamp_ns < last:
            why = f"joint states restarted: stamped {(last - stamp_ns) * 1e-9:.3f} s before the last one"
        elif (stamp_ns - last) * 1e-9 > self.max_gap:
            why = f"no joint state for {(stamp_ns - last) * 1e-9:.3f} s (max_state_gap {self.max_gap:g} s)"
        else:
            return None
        self.breaks += 1
        return why
