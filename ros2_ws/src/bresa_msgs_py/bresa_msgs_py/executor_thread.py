"""The slow side of a node: parameters, services and low-rate topics on an executor in a daemon thread.

Every node here has the same shape: its hot path (the controller's ticks, the sim's loop, the agent's
decisions) runs in the main thread, and a ``SingleThreadedExecutor`` spins the rest on another thread.
``prepare_node_process`` is the process set-up the node executables share, ``freeze_startup_heap`` the
collector's set-up once a node is built, ``run_node`` their main loop and its clean-up.

Ctrl-C: rclpy's SIGINT handler calls the handler before it, Python's, and then shuts the context down
from a thread of its own; Python's raises KeyboardInterrupt in the main thread whenever that next runs
Python. On a loaded machine that came after the loop had already seen the shut-down context and ended, in
the middle of the node's clean-up: the clean-up was cut short (the statistics unwritten) and the process
died of the signal (exit -2) with a traceback. So the Python handler that ``prepare_node_process``
installs (before ``rclpy.init``, which chains to it) raises only outside ``run_node``; inside, where
rclpy's handler is installed, the first SIGINT is rclpy's shutdown alone and a later one cuts the clean-up
short (exit 130, one line). The clean-up runs on a shut-down context, so a node's last publish there
cannot go out: the torque guard (its own handlers, context up until its last zero) zeroes the torque, or
in the sim the ``bresa`` profile's ``command_timeout``.
"""

from __future__ import annotations

import faulthandler
import gc
import signal
import sys
import threading
import traceback
from typing import Callable

import rclpy
from rclpy.exceptions import InvalidParameterTypeException
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions, get_current_signal_handlers_options

from bresa_msgs_py.hot_loop import HotLoop
from bresa_msgs_py.realtime import configure_sched_fifo
from bresa_msgs_py.shutdown import quiet_on_shutdown, shutdown_rclpy, shutting_down

INTERRUPTED_EXIT = 130
"""A node stopped by Ctrl-C before its loop, or by a second one during its clean-up (128 + SIGINT)."""

_sigint = {"running": False, "count": 0}


def _on_sigint(signum, frame) -> None:
    """Python's SIGINT handler in a node process (see the module docstring)."""
    _sigint["count"] += 1
    if not _sigint["running"] or _sigint["count"] > 1:
        raise KeyboardInterrupt


SWITCH_INTERVAL_S = 1e-4
"""The GIL passes between the main thread and the executor thread every 0.1 ms (Python's default is 5 ms,
a whole 1 kHz tick lost each time a message waits on the other thread)."""


def prepare_node_process(doc: str | None = None, args=None) -> None:
    """``kill -USR1 <pid>`` dumps every thread's stack; the GIL switches every ``SWITCH_INTERVAL_S``.
    With ``-h`` or ``--help`` in ``args`` (default: ``sys.argv``) before ``--ros-args``, prints the node's
    ``doc`` (its module docstring) and how to give it parameters, then exits 0 instead of starting it.
    Installs the process's Python SIGINT handler: call before ``rclpy.init``."""
    argv = list(sys.argv[1:] if args is None else args)
    own = argv[: argv.index("--ros-args")] if "--ros-args" in argv else argv
    if doc is not None and ("-h" in own or "--help" in own):
        print(
            f"{doc.strip()}\n\nParameters: --ros-args -p NAME:=VALUE ... or --ros-args --params-file FILE; "
            "topics remapped with -r FROM:=TO."
        )
        raise SystemExit(0)
    faulthandler.register(signal.SIGUSR1, all_threads=True)
    sys.setswitchinterval(SWITCH_INTERVAL_S)
    _sigint.update(running=False, count=0)
    signal.signal(signal.SIGINT, _on_sigint)


def freeze_startup_heap() -> None:
    """Move every object alive now (the modules, torch, MuJoCo and Pinocchio bindings, the built node:
    200 000-300 000 tracked objects) into the collector's permanent generation, so that no collection
    walks them again. A full collection of that heap stalls the 1 kHz loop for many ticks. The
    ticks allocate few tracked objects (a real-time run of the controller sees only young collections, and
    rarely an intermediate one), so such a stall would come rarely, after a long run; after the freeze it
    cannot. Call once, after start-up, before the hot loop."""
    gc.collect()
    gc.freeze()


class ExecutorThread:
    """``node``'s callbacks spun by a ``SingleThreadedExecutor`` in a daemon thread, from ``start()`` to ``stop()``.

    A callback that fails because rclpy is shutting down ends the thread quietly. Any other error is logged
    with its traceback and the executor goes on: one bad message or bug in one callback must not take the
    node's services, parameters and other topics with it (a critic update nested too deep for ``json``
    once ended the controller's executor thread, and with it its re-hold service)."""

    def __init__(self, node: Node, context: rclpy.context.Context | None = None):
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(node)
        self._node = node
        self._context = context
        self._stopping = False
        self._thread = threading.Thread(target=self._spin, name=f"{node.get_name()}-executor", daemon=True)

    def start(self) -> "ExecutorThread":
        self._thread.start()
        return self

    def _spin(self) -> None:
        with quiet_on_shutdown(self._context, closing=lambda: self._stopping):
            while True:
                try:
                    self.executor.spin()
                    return
                except Exception as exc:
                    if self._stopping or shutting_down(self._context):
                        raise  # (quiet_on_shutdown: the shutdown's doing)
                    self._node.get_logger().error(
                        f"a callback failed, the executor goes on: {type(exc).__name__}: {exc}\n"
                        + "".join(traceback.format_exception(exc, limit=-4))
                    )

    def stop(self, timeout_s: float = 2.0) -> None:
        """Shut the executor down and wait (up to ``timeout_s``) until its thread is out of its wait, so that
        the node can be destroyed under it."""
        self._stopping = True
        self.executor.shutdown(timeout_sec=timeout_s / 2)
        if self._thread.is_alive():
            self._thread.join(timeout=timeout_s)


class StartupError(Exception):
    """A node that cannot start (a bad parameter, a file it cannot load): its executable says why and exits 2."""


def start_node(make: Callable[[], Node], label: str, errors: tuple[type[BaseException], ...] = (ValueError,)) -> Node:
    """``make()`` after ``rclpy.init``; one of ``errors`` (the node's own start-up checks), or a parameter
    given with another type than the node declares (``-p speed:=1`` for a double), is printed as
    ``<label>: error: ...`` and becomes StartupError, with rclpy shut down (``main``: exit code 2). Ctrl-C
    before the node is built says so in one line and exits ``INTERRUPTED_EXIT``."""
    try:
        return make()
    except KeyboardInterrupt:
        print(f"{label}: interrupted while starting", file=sys.stderr, flush=True)
        shutdown_rclpy()
        raise SystemExit(INTERRUPTED_EXIT) from None
    except (*errors, InvalidParameterTypeException) as exc:
        why = str(exc)
        if isinstance(exc, InvalidParameterTypeException) and "'DOUBLE'" in why:
            why += " (a double needs a decimal point: 5.0, not 5)"
        print(f"{label}: error: {why}", flush=True)
        shutdown_rclpy()
        raise StartupError(why) from None


def run_node(
    node: Node,
    hot: HotLoop,
    loop: Callable[[], None],
    on_exit: Callable[[], None] = lambda: None,
    thread_priority: int = 0,
) -> None:
    """A node executable's life after ``rclpy.init`` and the node's constructor: ``loop()`` (the hot path,
    on ``hot``) in this thread and the node's other callbacks on an ``ExecutorThread``, until Ctrl-C,
    SIGTERM or the loop's end; then ``on_exit()`` (the node's last words: statistics, a final command),
    rclpy's shutdown, and the executor, the hot loop and the node, in that order. ``thread_priority`` > 0
    runs ``loop`` under SCHED_FIFO at that priority (``bresa_msgs_py.realtime``), the executor thread
    not (it is started first). Ctrl-C ends ``loop`` through rclpy's shutdown and never interrupts the
    clean-up; a second one does (exit ``INTERRUPTED_EXIT``, see the module docstring)."""
    name = node.get_name()  # (not after the node is destroyed)
    _sigint["running"] = _rclpy_takes_sigint()
    try:
        _run_and_clean_up(node, hot, loop, on_exit, thread_priority)
    except KeyboardInterrupt:
        print(f"{name}: interrupted again, clean-up cut short", file=sys.stderr, flush=True)
        raise SystemExit(INTERRUPTED_EXIT) from None


def _rclpy_takes_sigint() -> bool:
    """Whether a SIGINT reaches rclpy's handler, which ends the loop, before ours: else (a node that
    installs its own, or an ``rclpy.init`` without rclpy's) ours must raise, or Ctrl-C would end nothing."""
    takes = get_current_signal_handlers_options() in (SignalHandlerOptions.ALL, SignalHandlerOptions.SIGINT)
    return takes and signal.getsignal(signal.SIGINT) is _on_sigint


def _run_and_clean_up(node: Node, hot: HotLoop, loop, on_exit, thread_priority: int) -> None:
    freeze_startup_heap()
    slow = ExecutorThread(node).start()
    refused = configure_sched_fifo(thread_priority)
    if refused:
        node.get_logger().warn(refused)
    elif thread_priority:
        node.get_logger().info(f"hot loop under SCHED_FIFO, priority {thread_priority}")
    try:
        with quiet_on_shutdown():  # a publish racing the shutdown of the context on SIGINT is no error
            loop()
    finally:
        on_exit()
        shutdown_rclpy()  # SIGINT may shut the context down at any moment
        slow.stop()
        hot.destroy()
        node.destroy_node()
