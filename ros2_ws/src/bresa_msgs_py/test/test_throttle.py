"""The nodes' log throttle: once per period, counting what it held back."""

import pytest

from bresa_msgs_py.throttle import Throttle


def test_once_per_period_with_the_repeats_counted():
    now = [0.0]
    throttle = Throttle(1.0, clock=lambda: now[0])
    assert throttle() and throttle.note() == ""  # the first one is logged
    said = []
    for k in range(1, 2500):  # 2.5 s of a 1 kHz fault
        now[0] = k * 1e-3
        if throttle():
            said.append((now[0], throttle.suppressed))
    assert said == [(1.0, 999), (2.0, 999)]
    assert throttle.note() == " (999 more since the last)"


def test_a_bad_period_is_refused():
    with pytest.raises(ValueError, match="period_s"):
        Throttle(float("nan"))
