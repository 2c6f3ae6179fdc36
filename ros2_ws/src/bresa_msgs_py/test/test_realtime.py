"""SCHED_FIFO for a node's 1 kHz thread (``bresa_msgs_py.realtime``), on this machine's real scheduler."""

import os
import threading

import pytest

from bresa_msgs_py.realtime import check_priority, configure_sched_fifo


def test_the_priority_is_zero_or_one_to_99():
    assert check_priority(0) == 0 and check_priority(50) == 50 and check_priority("99") == 99
    for bad in (-1, 100):
        with pytest.raises(ValueError, match="thread_priority must be 0"):
            check_priority(bad)


def test_fifo_applies_to_the_calling_thread_or_says_why_not():
    before = os.sched_getscheduler(0)
    seen = {}

    def worker():
        seen["refused"] = configure_sched_fifo(10)
        seen["policy"] = os.sched_getscheduler(0)
        seen["priority"] = os.sched_getparam(0).sched_priority

    t = threading.Thread(target=worker)
    t.start()
    t.join()
    if seen["refused"] is None:  # permitted here (root or an rtprio limit)
        assert seen["policy"] == os.SCHED_FIFO and seen["priority"] == 10
    else:
        assert "SCHED_FIFO" in seen["refused"] or "permission" in seen["refused"]
        assert seen["policy"] == before
    assert os.sched_getscheduler(0) == before  # another thread's policy is its own
    assert configure_sched_fifo(0) is None and os.sched_getscheduler(0) == before
