"""Shutting rclpy down at the end of a node's main, whoever gets there first.

rclpy's SIGINT handler shuts the context down from its own thread; ``try_shutdown`` checks ``ok()``
and then shuts down, so the handler can win in between and the call raises "rcl_shutdown already
called". An exception there skipped the rest of a node's clean-up, and its executor thread, still in
C++ at interpreter exit, aborted the process (exit -6): seen once in the sim-restart test.

The handler also works in two steps (wake the waits, then shut the contexts down), so a node's thread
can see an rclpy call fail while ``ok()`` is still true; ``shutting_down`` gives it a moment to tell.
A failure that is not the race (the context still up afterwards) is raised again.
"""

from __future__ import annotations

import time
from contextlib import contextmanager
from typing import Callable, Iterator

import rclpy
from rclpy.executors import ExternalShutdownException


def shutdown_rclpy(context: rclpy.context.Context | None = None) -> None:
    """Shut ``context`` (default: the global one) down unless it already is, racing SIGINT safely."""
    try:
        if context is None:
            rclpy.try_shutdown()
        else:
            context.try_shutdown()
    except RuntimeError:  # (rclpy's RCLError is one; rclpy exports it only from its private rclpy.impl)
        if context.ok() if context is not None else rclpy.ok():
            raise  # not the race: a real failure


def shutting_down(context: rclpy.context.Context | None = None, grace_s: float = 0.05) -> bool:
    """Whether ``context`` (default: the global one) is shut down or shuts down within ``grace_s``: for an
    rclpy call that just failed, True means "the shutdown's doing, stop quietly", False "a real error"."""
    ok = context.ok if context is not None else rclpy.ok
    deadline = time.monotonic() + grace_s
    while ok():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.001)
    return True


@contextmanager
def quiet_on_shutdown(
    context: rclpy.context.Context | None = None, closing: Callable[[], bool] = lambda: False
) -> Iterator[None]:
    """Run a spin or loop of a node, ending it quietly when rclpy shuts down (Ctrl-C, SIGTERM, ``closing()``
    true: the caller's own close) and raising anything else: a callback or publish that fails because the
    context goes away under it is the shutdown's doing, not an error."""
    try:
        yield
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        if not closing() and not shutting_down(context):
            raise
