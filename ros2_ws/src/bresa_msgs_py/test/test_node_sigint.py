"""Ctrl-C in a node process (``prepare_node_process``, ``start_node``, ``run_node``), each case a real rclpy
node in a process of its own: the first SIGINT ends the loop through rclpy's shutdown and never cuts the
clean-up short, even where its KeyboardInterrupt would come after the loop had ended (the race that made
the sim die of the signal in CI); a second one does, in one line; one before the node is built too."""

import os
import signal
import subprocess
import sys
import textwrap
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
        for _ in range(100 if case == "late" else 30000):  # Python running, where a KeyboardInterrupt lands
            time.sleep(0.001)
        print("clean-up done", flush=True)

    run_node(node, hot, loop, on_exit)
    print("exit 0", flush=True)
    """
)


def _start(case: str) -> subprocess.Popen:
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=DOMAIN_ID)
    return subprocess.Popen(
        [sys.executable, "-c", NODE, case], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env
    )


def _wait_for(proc: subprocess.Popen, line: str, timeout_s: float = 60.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        got = proc.stdout.readline()
        if got.strip() == line:
            return
        assert got or proc.poll() is None, f"exited {proc.poll()} before {line!r}: {proc.stderr.read()}"
    raise AssertionError(f"no {line!r} in {timeout_s} s")


def test_a_sigint_after_the_loop_has_ended_does_not_cut_the_clean_up_short():
    proc = _start("late")
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert out.split() == "cleaning clean-up done exit 0".split()
    assert "Traceback" not in err and "KeyboardInterrupt" not in err


def test_the_first_sigint_ends_the_loop_and_a_second_cuts_the_clean_up_short_in_one_line():
    proc = _start("twice")
    try:
        _wait_for(proc, "ready")
        proc.send_signal(signal.SIGINT)
        _wait_for(proc, "cleaning")
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=20)
    finally:
        proc.kill()
    assert proc.returncode == 130, err
    assert "clean-up done" not in out
    assert err.strip() == "sigint_probe: interrupted again, clean-up cut short"


def test_a_sigint_while_the_node_is_built_exits_130_in_one_line():
    proc = _start("start")
    try:
        _wait_for(proc, "building")
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=20)
    finally:
        proc.kill()
    assert proc.returncode == 130, err
    assert err.strip() == "probe: interrupted while starting"
