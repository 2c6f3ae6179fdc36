"""The fault catalogue's client of a running graph (``python -m bresa_agent.faults.hostile_node PLAN.json``):
hostile messages at a rate on every topic the graph's nodes subscribe to, joint states with a stamp that
jumps, and a watch over the torques the arm is sent. Its plan and its counts are JSON files
(``bresa_agent.faults.graph_faults`` and ``graph_kills`` write the one and read the other).

Each target topic gets, round-robin, the hostile messages of its type (``faults.hostile_messages``: every field NaN,
inf, huge, empty or oversized), serialized once and published as bytes, after a baseline of quiet. The watch
takes every command on the watched topics (the effort controller's input, the guard's output) raw, tells
its own hostile ones from the controller's by their bytes, and checks the controller's: 7 finite torques
within the FR3's limits. After the flood: copies of the graph's newest joint state stamped a second back or
ahead (a clock that jumps), and valid critic updates that name damaged files."""

from __future__ import annotations

import importlib
import json
import sys
import threading
import time
from pathlib import Path

import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState as JointStateMsg

from bresa_agent.faults.hostile_messages import VARIANTS, hostile
from bresa_msgs_py import qos
from bresa_msgs_py.contract import ContractError
from bresa_msgs_py.robot import EffortCommand
from bresa_msgs_py.topics import message_type

TORQUE_LIMITS = np.array([87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0])
"""Nm, the FR3's joint torque limits (``bresa_core.robot_model.TORQUE_LIMITS``)."""
QOS = {"sensor": qos.sensor_qos, "event": qos.event_qos, "critic": qos.critic_qos}


def _type(name: str):
    package, kind, cls = name.split("/")
    return getattr(importlib.import_module(f"{package}.{kind}"), cls)


class Watch:
    """The commands seen on one topic: the controller's (not ours), each checked, with its arrival time."""

    def __init__(self, ours: set[bytes]) -> None:
        self.ours, self.lock = ours, threading.Lock()
        self.times: list[int] = []
        self.malformed = self.over_limit = self.hostile_seen = 0
        self.max_ratio = 0.0

    def __call__(self, data: bytes) -> None:
        if data in self.ours:
            self.hostile_seen += 1
            return
        now = time.time_ns()
        try:
            tau = EffortCommand.from_cdr(data).effort
        except ContractError:
            bad, ratio = True, float("inf")
        else:
            ratio, bad = float(np.max(np.abs(tau) / TORQUE_LIMITS)), False
        with self.lock:
            self.times.append(now)
            self.malformed += bad
            self.over_limit += (not bad) and ratio > 1.0 + 1e-9
            self.max_ratio = max(self.max_ratio, ratio)

    def counts(self) -> dict:
        return {
            "times_ns": self.times,
            "malformed": self.malformed,
            "over_limit": self.over_limit,
            "max_share_of_limit": self.max_ratio,
            "hostile_seen": self.hostile_seen,
        }


class States:
    """The newest joint state of the graph's own (not one this client injected)."""

    def __init__(self) -> None:
        self.latest = None
        self.injected: set[tuple[int, int]] = set()

    def __call__(self, msg) -> None:
        if (msg.header.stamp.sec, msg.header.stamp.nanosec) not in self.injected:
            self.latest = msg


def _inject(node, states: States, plan: dict) -> dict:
    """Copies of the newest joint state with the stamp moved by each of ``plan["shifts_s"]``, ``plan["count"]``
    times each, ``plan["every_s"]`` apart: a clock that jumps back or ahead."""
    done = {str(shift): 0 for shift in plan.get("shifts_s", [])}
    if not done:
        return done
    pub = node.create_publisher(JointStateMsg, "/joint_states", qos.sensor_qos())
    time.sleep(1.0)  # (matched)
    used = None
    for shift in plan["shifts_s"]:
        for _ in range(plan["count"]):
            deadline = time.monotonic() + 10.0  # a state of the graph's own, newer than the last one copied
            while (states.latest is None or states.latest is used) and time.monotonic() < deadline:
                time.sleep(0.005)
            if states.latest is None or states.latest is used:
                done["no state for 10 s"] = 1
                return done
            used = states.latest
            msg = deserialize_message(serialize_message(used), JointStateMsg)  # (a copy)
            ns = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec + int(shift * 1e9)
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(max(ns, 0), 10**9)
            states.injected.add((msg.header.stamp.sec, msg.header.stamp.nanosec))
            pub.publish(msg)
            done[str(shift)] += 1
            time.sleep(plan["every_s"])
    return done


def _actions(node, actions: list) -> int:
    """Valid actions (``[seq, dx, dy, K1, K2]``) on /bresa/action, as the agent sends them."""
    from bresa_msgs_py.events import ActionCommand

    if not actions:
        return 0
    pub = node.create_publisher(message_type("action"), "/bresa/action", qos.event_qos())
    deadline = time.monotonic() + 10.0
    while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
        time.sleep(0.05)
    for seq, dx, dy, k1, k2 in actions:
        pub.publish(ActionCommand(int(seq), np.array([dx, dy]), k1, k2, False, 0, time.time_ns()).to_msg())
    time.sleep(0.5)  # (delivered)
    return len(actions)


def _critic_updates(node, updates: list) -> int:
    """Valid critic updates (``[path, version]``) that name the given files: the controller loads each."""
    from bresa_msgs_py.events import CriticUpdate

    if not updates:
        return 0
    pub = node.create_publisher(message_type("critic"), "/bresa/critic", qos.critic_qos())
    time.sleep(1.0)
    for path, version in updates:
        pub.publish(CriticUpdate(path, int(version), time.time_ns()).to_msg())
        time.sleep(1.0)  # (latched, KEEP_LAST 1: one at a time)
    return len(updates)


def main(argv: list[str]) -> int:
    plan = json.loads(Path(argv[0]).read_text())
    rclpy.init()
    node = rclpy.create_node("bresa_faults_client")
    payloads = {}  # topic -> [bytes per variant]
    pubs = {}
    for target in plan["targets"]:
        msg_type = _type(target["type"])
        payloads[target["topic"]] = [serialize_message(hostile(msg_type, v)) for v in VARIANTS]
        pubs[target["topic"]] = node.create_publisher(msg_type, target["topic"], QOS[target["qos"]]())
    ours = {p for ps in payloads.values() for p in ps}
    watches = {}
    for topic in plan["watch"]:
        watches[topic] = Watch(ours)
        node.create_subscription(
            _type("std_msgs/msg/Float64MultiArray"), topic, watches[topic], qos.sensor_qos(10), raw=True
        )
    states = States()
    node.create_subscription(JointStateMsg, "/joint_states", states, qos.sensor_qos())
    executor = SingleThreadedExecutor()
    executor.add_node(node)

    def spin() -> None:
        while rclpy.ok():
            try:
                executor.spin_once(timeout_sec=0.05)
            except Exception:  # the context shut down under the spin
                return

    thread = threading.Thread(target=spin, daemon=True)
    thread.start()
    out = {"sent": {t: 0 for t in payloads}, "variants": [v.name for v in VARIANTS]}
    try:
        time.sleep(plan["match_s"])  # (discovery: every publisher matched before the baseline)
        out["actions"] = _actions(node, plan.get("actions", []))
        out["baseline_ns"] = [time.time_ns()]
        time.sleep(plan.get("baseline_s", 0.0))
        out["baseline_ns"].append(time.time_ns())
        out["flood_ns"] = [time.time_ns()]
        if pubs:
            _flood(pubs, payloads, out["sent"], plan["rate"], plan["seconds"])
            time.sleep(0.5)  # the last ones delivered
        out["flood_ns"].append(time.time_ns())
        out["injected"] = _inject(node, states, plan.get("inject", {}))
        out["critic_updates"] = _critic_updates(node, plan.get("critic_updates", []))
    finally:
        out["watch"] = {t: w.counts() for t, w in watches.items()}
        Path(plan["out"]).write_text(json.dumps(out))
        rclpy.try_shutdown()
        thread.join(timeout=2.0)
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
    return 0


def _flood(pubs, payloads, sent, rate: float, seconds: float) -> None:
    """Round-robin over the topics, each topic's variants in turn, at ``rate`` messages per second."""
    order = [(t, k) for k in range(len(VARIANTS)) for t in payloads]
    t0, i = time.monotonic(), 0
    while (now := time.monotonic()) - t0 < seconds:
        if i > (now - t0) * rate:
            time.sleep(min(0.001, 1.0 / rate))
            continue
        topic, k = order[i % len(order)]
        pubs[topic].publish(payloads[topic][k])
        sent[topic] += 1
        i += 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
