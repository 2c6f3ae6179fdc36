"""Ctrl-C in a node process (``prepare_node_process``, ``start_node``, ``run_node``), each case a real rclpy
node in a process of its own: the first SIGINT ends the loop through rclpy's shutdown and never cuts the
clean-up short, even where its KeyboardInterrupt would come after the loop had ended (the race that made
the sim die of the signal in CI); a second one does, in one line; one before the node is built too."""

import os
import queue
import signal
import subprocess
import sys
import textwrap
import threading
import time

from ros_domains import ros_domain

DOMAIN_ID = ros_domain(39)

NODE = textwrap.dedent(
    """
    import os, signal, sys, time
    import rclpy
    from rclpy.node import Node
    from bresa_msgs_py.executor_thread import prepare_node_process, run_node, start_node
    from bresa_msgs_py.hot_loop import HotLoop

    case = sys.argv[1]
    prepare_node_process()
    if case == "no_rclpy_handler":
        rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    else:
        rclpy.init()

    def build():
        if case == "start":
            print("building", flush=True)
            time.sleep(30)
        return Node("sigint_probe")

    node = start_node(build, "probe")
    hot = HotLoop(node)

    def loop():
        if case == "late":
            return  # the loop has ended by itself; the SIGINT's KeyboardInterrupt comes in the clean-up
        print("ready", flush=True)
        hot.spin()

    def on_exit():
        if case == "late":
            os.kill(os.getpid(), signal.SIGINT)
        print("cleaning", flush=True)
        for _ in range(30000 if case == "twice" else 100):  # Python running, where a KeyboardInterrupt lands
            time.sleep(0.001)
        print("clean-up done", flush=True)

    run_node(node, hot, loop, on_exit)
    print("exit 0", flush=True)
    """
)


class NodeProcess:
    """The node process of ``case``, its stdout read on a thread of its own so that a wait has a deadline
    even where the node hangs (a SIGINT that ends nothing)."""

    def __init__(self, case: str):
        env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=DOMAIN_ID)
        self.proc = subprocess.Popen(
            [sys.executable, "-c", NODE, case], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env
        )
        self.lines: queue.Queue = queue.Queue()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            self.lines.put(line.strip())
        self.lines.put(None)

    def wait_for(self, line: str, timeout_s: float = 60.0) -> None:
        deadline = time.monotonic() + timeout_s
        while (left := deadline - time.monotonic()) > 0:
            try:
                got = self.lines.get(timeout=left)
            except queue.Empty:
                break
            if got == line:
                return
            assert got is not None, f"exited {self.proc.wait()} before {line!r}: {self.proc.stderr.read()}"
        raise AssertionError(f"no {line!r} in {timeout_s} s")

    def end(self, timeout_s: float = 20.0) -> tuple[int, list[str], str]:
        """(exit code, the stdout lines not read yet, stderr); killed where it does not exit in ``timeout_s``."""
        try:
            code = self.proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            raise AssertionError(f"still running {timeout_s} s on") from None
        out = []
        while (line := self.lines.get(timeout=5)) is not None:
            out.append(line)
        return code, out, self.proc.stderr.read()


def test_a_sigint_after_the_loop_has_ended_does_not_cut_the_clean_up_short():
    code, out, err = NodeProcess("late").end(60)
    assert code == 0, err
    assert out == ["cleaning", "clean-up done", "exit 0"]
    assert "Traceback" not in err and "KeyboardInterrupt" not in err


def test_the_first_sigint_ends_the_loop_and_a_second_cuts_the_clean_up_short_in_one_line():
    node = NodeProcess("twice")
    node.wait_for("ready")
    node.proc.send_signal(signal.SIGINT)
    node.wait_for("cleaning")
    node.proc.send_signal(signal.SIGINT)
    code, out, err = node.end()
    assert code == 130, err
    assert "clean-up done" not in out
    assert err.strip() == "sigint_probe: interrupted again, clean-up cut short"


def test_where_rclpy_does_not_take_sigint_the_first_one_interrupts_the_loop():
    node = NodeProcess("no_rclpy_handler")  # rclpy.init(signal_handler_options=NO): absorbing it would end nothing
    node.wait_for("ready")
    node.proc.send_signal(signal.SIGINT)
    code, out, err = node.end()
    assert code == 0, err
    assert out == ["cleaning", "clean-up done", "exit 0"]


def test_a_sigint_while_the_node_is_built_exits_130_in_one_line():
    node = NodeProcess("start")
    node.wait_for("building")
    node.proc.send_signal(signal.SIGINT)
    code, out, err = node.end()
    assert code == 130, err
    assert err.strip() == "probe: interrupted while starting"
