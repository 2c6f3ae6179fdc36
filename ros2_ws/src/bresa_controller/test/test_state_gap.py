"""A break in the joint-state stream by the states' stamps (``bresa_controller.state_gap``)."""

import pytest

from bresa_controller.state_gap import StateGap

MS = 1_000_000


def test_a_gap_longer_than_max_gap_or_a_stamp_before_the_last_is_a_break():
    gap = StateGap(0.5)
    assert [gap.check(t * MS) for t in (0, 1, 2, 501)] == [None, None, None, None]  # 499 ms: no break
    assert gap.check(1002 * MS) == "no joint state for 0.501 s (max_state_gap 0.5 s)"
    assert gap.check(1002 * MS) is None  # the same stamp again: no break
    assert gap.check(3 * MS) == "joint states restarted: stamped 0.999 s before the last one"
    assert gap.check(4 * MS) is None and gap.breaks == 2


def test_max_gap_0_checks_nothing_and_a_bad_max_gap_is_refused():
    gap = StateGap(0.0)
    assert gap.check(10**12) is None and gap.check(0) is None and gap.breaks == 0
    for bad in (-0.1, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="max_state_gap must be >= 0 s"):
            StateGap(bad)
