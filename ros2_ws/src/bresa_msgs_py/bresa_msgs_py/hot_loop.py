"""The 1 kHz inputs of a node, waited on and dispatched in the calling thread, without an executor.

rclpy's executors rebuild their wait set from every entity of every node on each wait (subscriptions,
parameter services, timers, QoS event handlers) and run each callback as a Task: a large share of a
1 kHz tick per message, so a round trip between two processes is much slower with a
SingleThreadedExecutor on the answering side (a node with ten other entities) than with this loop
(docs/graph_benchmarks.md has the ratio). At 1 kHz, with a joint state and a wrench per tick, that is
the controller's whole budget.

A ``HotLoop`` owns a hidden node of its own (``_<name>_hot``: ``ros2 node list`` hides names that start
with ``_``) that no executor spins, and waits only on the subscriptions made through it plus a guard
condition (``wake``). The owning node keeps its executor, on another thread, for everything else:
parameters, services, the low-rate topics. Callbacks run in the thread that calls ``spin_once``/``spin``.
"""

from __future__ import annotations

from typing import Any, Callable

from rclpy.guard_condition import GuardCondition
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node

from bresa_msgs_py.shutdown import shutting_down


class HotLoop:
    """Subscriptions served by a dedicated wait in the calling thread (see the module docstring)."""

    def __init__(self, owner: Node):
        self.context = owner.context
        name = f"_{owner.get_name()}_hot"
        # the process's remaps apply (topics), but its ``__node:=`` one would name this node as the owner:
        # a node-local rename takes precedence over it
        self.node = Node(
            name,
            namespace=owner.get_namespace(),
            context=self.context,
            start_parameter_services=False,
            cli_args=["--ros-args", "-r", f"__node:={name}"],
        )
        self._subscriptions: list[Any] = []
        self._guard = GuardCondition(None, None, context=self.context)
        self._wait_set = None

    def create_subscription(self, msg_type, topic: str, callback: Callable[[Any], None], qos, raw: bool = False):
        """A subscription whose callback runs in ``spin_once``; the order of creation is the order in
        which the messages of one wake-up are handed out. With ``raw`` the callback gets the serialized
        bytes (``bresa_msgs_py.cdr`` reads them)."""
        sub = self.node.create_subscription(msg_type, topic, callback, qos, raw=raw)
        self._subscriptions.append(sub)
        self._wait_set = None
        return sub

    def wake(self) -> None:
        """Make the current or next wait return (thread-safe): for work handed over by another thread."""
        self._guard.trigger()

    def spin_once(self, timeout_s: float) -> int:
        """Wait up to ``timeout_s`` (0: poll) for a message or a ``wake``, then run the callback of every
        message taken; returns how many ran. A shut-down context returns 0 at once."""
        if not self.context.ok():
            return 0
        ws = self._wait_set
        if ws is None:
            ws = self._wait_set = _rclpy.WaitSet(len(self._subscriptions), 1, 0, 0, 0, 0, self.context.handle)
        ws.clear_entities()
        for sub in self._subscriptions:
            ws.add_subscription(sub.handle)
        ws.add_guard_condition(self._guard.handle)
        try:
            ws.wait(int(timeout_s * 1e9))
        except _rclpy.RCLError:
            if shutting_down(self.context):
                return 0  # the context was shut down (SIGINT) during the wait
            raise
        ready = ws.get_ready_entities("subscription")  # a take from an empty subscription is not free
        ran = 0
        for sub in self._subscriptions:
            if sub.handle.pointer not in ready:
                continue
            while (taken := self._take(sub)) is not None:
                sub.callback(taken[0])
                ran += 1
        return ran

    def _take(self, sub):
        try:
            return sub.handle.take_message(sub.msg_type, sub.raw)
        except Exception:  # e.g. pybind's "Unable to convert call argument" while SIGINT tears rclpy down
            if shutting_down(self.context):
                return None
            raise

    def spin(self, after_wait: Callable[[], None] | None = None, timeout_s: float = 0.1) -> None:
        """``spin_once`` until the context shuts down; ``after_wait()`` after every wake-up or timeout."""
        while self.context.ok():
            self.spin_once(timeout_s)
            if after_wait is not None and self.context.ok():
                after_wait()

    def destroy(self) -> None:
        """Call from the spinning thread once it has stopped spinning."""
        self._wait_set = None
        self._guard.destroy()
        self.node.destroy_node()
