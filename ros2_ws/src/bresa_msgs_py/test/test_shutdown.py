"""Shutting rclpy down at the end of a node's main: quiet when the SIGINT handler got there first; and
telling a failure caused by a shutdown in progress from a real one."""

import threading

import pytest
import rclpy
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

from bresa_msgs_py.shutdown import shutdown_rclpy, shutting_down

from ros_domains import ros_domain


@pytest.fixture(autouse=True)
def _loopback(monkeypatch):
    """rclpy.init with discovery on loopback and a domain of this file's own, as in every test that
    starts rclpy (these make no node, so nothing is discovered either way)."""
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    monkeypatch.setenv("ROS_DOMAIN_ID", ros_domain(5))


class _Raced:
    """A context that the SIGINT handler shut down between try_shutdown's ok() and its shutdown()."""

    def __init__(self, still_ok: bool):
        self.still_ok = still_ok

    def try_shutdown(self):
        raise _rclpy.RCLError("failed to shutdown: rcl_shutdown already called on the given context")

    def ok(self):
        return self.still_ok


def test_shutdown_tolerates_losing_the_race_and_nothing_else():
    context = rclpy.Context()
    rclpy.init(context=context)
    shutdown_rclpy(context)
    assert not context.ok()
    shutdown_rclpy(context)  # twice: quiet
    shutdown_rclpy(_Raced(still_ok=False))  # lost the race: quiet
    with pytest.raises(_rclpy.RCLError):
        shutdown_rclpy(_Raced(still_ok=True))  # a real failure: raised


def test_shutting_down_waits_a_moment_for_a_shutdown_in_progress():
    context = rclpy.Context()
    rclpy.init(context=context)
    assert not shutting_down(context, grace_s=0.02)  # running: a failure now would be a real error
    threading.Timer(0.02, context.try_shutdown).start()  # the handler's second step, a moment later
    assert shutting_down(context, grace_s=2.0)
    assert shutting_down(context, grace_s=0.0)
