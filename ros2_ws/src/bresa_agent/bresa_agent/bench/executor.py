"""``bresa bench executor``: the nodes' 1 kHz wait (``bresa_msgs_py.hot_loop``) against rclpy's EventsExecutor.

The node graph's hot paths (the controller's tick per joint state, the sim's command, the agent's result)
wait on their 1 kHz topics with ``HotLoop``, which uses rclpy's private ``WaitSet``. rclpy 7.1's
``rclpy.experimental.EventsExecutor`` is the public alternative. This measures the two where it matters: a
ping-pong between two processes over Fast DDS, the answering process shaped like the controller node (a
node with its parameter services and a few publishers), answering with one of:

- ``hot``: the owner node on a ``SingleThreadedExecutor`` in a daemon thread (as every node here runs its
  slow side) and the ping answered by ``HotLoop.spin`` in the main thread;
- ``events``: one node, its subscription and its parameter services on an ``EventsExecutor`` in the main
  thread, in a ``spin_once`` loop (its ``spin()`` delivered no message at all, the subscription matched).

The pinging side (this process) is the same for both: it sends a joint state and waits for its echo,
at most one every millisecond. Each mode runs ``rounds`` times, alternating, so that both see the same
machine; the figures are the round trip's percentiles and the answering process's CPU time per answer.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from typing import Any, Sequence

import numpy as np

MODES = ("hot", "events")
PING, PONG = "/bench_executor/ping", "/bench_executor/pong"
DOMAIN_ID = "87"
"""The ROS domain of the measurement where ``ROS_DOMAIN_ID`` names none (its own: no other node of this project's
graph answers there); as ``bench graph``, a ``ROS_DOMAIN_ID`` set (a test session's) is kept."""


def _qos():
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.BEST_EFFORT)


def pong(mode: str) -> None:
    """The answering process: echo every ping until SIGTERM or SIGINT."""
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from bresa_msgs_py.executor_thread import ExecutorThread
    from bresa_msgs_py.hot_loop import HotLoop

    rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.ALL)
    node = Node("bench_executor_pong")
    for name in ("status", "torque", "event"):  # the controller's other entities, idle here
        node.create_publisher(JointState, f"/bench_executor/{name}", 10)
    out = node.create_publisher(JointState, PONG, _qos())
    try:
        if mode == "hot":
            ExecutorThread(node).start()
            hot = HotLoop(node)
            hot.create_subscription(JointState, PING, out.publish, _qos())
            hot.spin()
        else:
            from rclpy.experimental import EventsExecutor

            node.create_subscription(JointState, PING, lambda m: out.publish(m), _qos())
            executor = EventsExecutor()
            executor.add_node(node)
            while rclpy.ok():  # (its spin() delivered no message in rclpy 7.1.6 here; spin_once does)
                executor.spin_once(0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass


def _cpu_s(pid: int) -> float:
    """The user and system CPU seconds of process ``pid`` so far (``/proc/<pid>/stat``)."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _echoed(answered: list, stamp: float) -> bool:
    """Whether the echo of the ping sent at ``stamp`` is among the answers (a late one of an earlier ping is not)."""
    return any(len(m.position) and m.position[0] == stamp for m in answered)


def _ping_round(node, hot, pub, seconds: float, answered: list) -> tuple[list[float], int]:
    """Round trips (s) for ``seconds``: a joint state, then its echo or a 10 ms timeout, at most one per ms."""
    from sensor_msgs.msg import JointState

    msg, trips, lost = JointState(), [], 0
    msg.name = [f"fr3_joint{i}" for i in range(1, 8)]
    msg.position, msg.velocity, msg.effort = [0.0] * 7, [0.0] * 7, [0.0] * 7
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        start = time.perf_counter()
        answered.clear()
        msg.position[0] = start
        pub.publish(msg)
        while not _echoed(answered, start) and time.perf_counter() - start < 0.01:
            hot.spin_once(0.01)
        if _echoed(answered, start):
            trips.append(time.perf_counter() - start)
        else:
            lost += 1
        if (rest := 1e-3 - (time.perf_counter() - start)) > 0:
            time.sleep(rest)
    return trips, lost


def _wait_for_answers(hot, pub, answered: list, timeout_s: float = 20.0) -> None:
    """Ping until the answering process answers (its discovery), or RuntimeError."""
    from sensor_msgs.msg import JointState

    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        answered.clear()
        pub.publish(JointState())
        hot.spin_once(0.05)
        if answered:
            return
    raise RuntimeError(f"the answering process did not answer within {timeout_s:.0f} s")


def bench_executor(seconds: float = 5.0, rounds: int = 2) -> dict[str, Any]:
    """Both modes, ``rounds`` times each, alternating; figures per mode and their ratios (events over hot),
    and each round's round-trip p50 (``<mode>_round_trip_us_p50_per_round``: how much a round varies)."""
    domain = os.environ.get("ROS_DOMAIN_ID") or DOMAIN_ID
    env = {**os.environ, "ROS_DOMAIN_ID": domain, "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    os.environ.update(ROS_DOMAIN_ID=domain, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    import rclpy
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from bresa_msgs_py.hot_loop import HotLoop

    rclpy.init()
    node = Node("bench_executor_ping")
    answered: list = []
    hot = HotLoop(node)
    hot.create_subscription(JointState, PONG, answered.append, _qos())
    pub = node.create_publisher(JointState, PING, _qos())
    trips: dict[str, list[float]] = {m: [] for m in MODES}
    cpu: dict[str, float] = dict.fromkeys(MODES, 0.0)
    lost: dict[str, int] = dict.fromkeys(MODES, 0)
    per_round: dict[str, list[float]] = {m: [] for m in MODES}
    try:
        for _ in range(rounds):
            for mode in MODES:
                proc = subprocess.Popen(
                    [sys.executable, "-m", "bresa_agent.bench.executor", mode], env=env, stdin=subprocess.DEVNULL
                )
                try:
                    _wait_for_answers(hot, pub, answered)
                    before = _cpu_s(proc.pid)
                    got, missed = _ping_round(node, hot, pub, seconds, answered)
                    cpu[mode] += _cpu_s(proc.pid) - before
                    trips[mode] += got
                    lost[mode] += missed
                    per_round[mode].append(float(np.percentile(np.asarray(got) * 1e6, 50)) if got else float("nan"))
                finally:
                    proc.terminate()
                    proc.wait(timeout=10)
    finally:
        hot.destroy()
        node.destroy_node()
        rclpy.try_shutdown()
    r = _figures(trips, cpu, lost, seconds, rounds)
    r.update({f"{m}_round_trip_us_p50_per_round": per_round[m] for m in MODES})
    return r


def _figures(trips, cpu, lost, seconds: float, rounds: int) -> dict[str, Any]:
    """Per mode: answers, losses, the round trip's p50 and p99 (us), CPU per answer (us); the ratios."""
    r: dict[str, Any] = {"seconds_per_round": seconds, "rounds": rounds}
    for mode in MODES:
        t = np.asarray(trips[mode]) * 1e6
        r[f"{mode}_answers"], r[f"{mode}_lost"] = len(t), lost[mode]
        r[f"{mode}_round_trip_us_p50"] = float(np.percentile(t, 50)) if len(t) else float("nan")
        r[f"{mode}_round_trip_us_p99"] = float(np.percentile(t, 99)) if len(t) else float("nan")
        r[f"{mode}_cpu_us_per_answer"] = 1e6 * cpu[mode] / len(t) if len(t) else float("nan")
    for fig in ("round_trip_us_p50", "round_trip_us_p99", "cpu_us_per_answer"):
        r[f"events_over_hot_{fig}"] = r[f"events_{fig}"] / r[f"hot_{fig}"]
    return r


def print_executor(r: dict[str, Any]) -> None:
    print(f"{r['rounds']} rounds of {r['seconds_per_round']:.0f} s per mode, alternating")
    print(f"{'':28}{'hot_loop':>12}{'EventsExecutor':>16}{'events/hot':>12}")
    for fig, label in (
        ("round_trip_us_p50", "round trip p50 (us)"),
        ("round_trip_us_p99", "round trip p99 (us)"),
        ("cpu_us_per_answer", "answering CPU/answer (us)"),
    ):
        print(f"{label:28}{r[f'hot_{fig}']:>12.1f}{r[f'events_{fig}']:>16.1f}{r[f'events_over_hot_{fig}']:>12.2f}")
    print(f"{'answers (lost)':28}{r['hot_answers']:>7} ({r['hot_lost']}){r['events_answers']:>11} ({r['events_lost']})")


def main(argv: Sequence[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    if len(args) != 1 or args[0] not in MODES:
        print(f"usage: python -m bresa_agent.bench.executor {{{','.join(MODES)}}}", file=sys.stderr)
        return 2
    pong(args[0])
    return 0


if __name__ == "__main__":
    sys.exit(main())
