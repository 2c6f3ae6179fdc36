"""bresa_controller.ft_watch: joint states counted between F/T wrenches."""

import pytest

from bresa_controller.ft_watch import NO_WRENCH_YET, WrenchWatch


def test_before_the_first_wrench_the_reading_is_lost_and_nothing_counts_as_stale():
    watch = WrenchWatch(max_ticks=50)
    for _ in range(5):
        watch.state()
    assert watch.lost and not watch.fresh
    assert watch.stale_ticks == 0 and watch.max_gap == 0
    assert watch.why(0.001, "/ft").startswith("no F/T wrench yet (is the sensor's driver publishing /ft?")


def test_a_wrench_with_each_state_is_fresh_and_never_stale():
    watch = WrenchWatch(max_ticks=50)
    for _ in range(100):
        watch.wrench()
        watch.state()
        assert watch.fresh and not watch.lost
    assert watch.stale_ticks == 0 and watch.max_gap == 0


def test_states_without_a_wrench_count_as_stale_then_lost_after_max_ticks():
    watch = WrenchWatch(max_ticks=3)
    watch.wrench()
    gaps = []
    for _ in range(5):
        watch.state()
        gaps.append((watch.fresh, watch.lost))
    # the first state after the wrench reads it fresh; 2 and 3 read an old one; from 4 on it is lost
    assert gaps == [(True, False), (False, False), (False, False), (False, True), (False, True)]
    assert watch.stale_ticks == 4 and watch.max_gap == 5
    assert "no F/T wrench for 5 ms of joint states" in watch.why(0.001, "/ft")
    watch.wrench()
    watch.state()
    assert watch.fresh and not watch.lost and watch.max_gap == 5  # back, and the record kept


def test_max_ticks_0_never_loses_the_reading():
    watch = WrenchWatch(0)
    for _ in range(10):
        watch.state()
    assert not watch.lost and watch.gap == NO_WRENCH_YET + 10
    with pytest.raises(ValueError, match="max_ticks"):
        WrenchWatch(-1)


def test_a_request_before_the_first_wrench_waits_for_it_from_another_thread():
    """A homing asked for at start-up: the service's thread waits while the ticks' thread is still to see
    the sensor's first wrench (DDS matched its topic after the joint states')."""
    import threading
    import time

    watch = WrenchWatch(max_ticks=50)
    watch.state()
    threading.Timer(0.2, watch.wrench).start()
    t0 = time.monotonic()
    assert watch.wait_first(timeout_s=5.0) and 0.15 < time.monotonic() - t0 < 2.0
    assert not WrenchWatch(max_ticks=50).wait_first(timeout_s=0.1)  # none came: the ticks say why
    assert not WrenchWatch(max_ticks=50).wait_first(timeout_s=5.0, ok=lambda: False)  # shutting down
    assert WrenchWatch(max_ticks=0).wait_first(timeout_s=5.0)  # no check (lockstep): no wait
