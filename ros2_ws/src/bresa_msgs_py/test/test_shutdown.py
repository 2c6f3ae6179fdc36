"""Shutting rclpy down at the end of a node's main: quiet when the SIGINT handler got there first."""
import pytest
import rclpy
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

from bresa_msgs_py.shutdown import shutdown_rclpy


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
