"""``ros2 run bresa_agent record --out FILE.mcap``: every topic of the graph into one MCAP file.

The recorder discovers nothing: it subscribes the graph's known topics (``mcap_recording.graph_topics``:
the TopicNames topics, renamed by its ``topics.<key>`` parameters as every node is, plus
/sim/perturbation, /rosout and any ``--topic NAME:TYPE``) with the contract's QoS (bresa_msgs_py.qos;
a deeper history, which does not change matching), takes every message as serialized CDR bytes
(``raw=True``) and writes it with its receive time as log time and its source time as publish time.
SIGINT or SIGTERM closes the file (summary and footer) and exits 0; chunks are flushed every
``--flush-interval`` seconds, so a crash loses at most that much.
"""

from __future__ import annotations

import argparse
import importlib
import signal
import sys
import time
from functools import partial
from pathlib import Path
from typing import Sequence

import rclpy
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy

from bresa_agent.graph.mcap_recording import McapRecording, Topic, graph_topics
from bresa_msgs_py.qos import QOS_BY_TOPIC, event_qos, qos_for
from bresa_msgs_py.shutdown import shutdown_rclpy
from bresa_msgs_py.topics import TopicNames

ROSOUT_DEPTH = 1000
ROSOUT_LIFESPAN_S = 10
"""rcl's rosout publisher QoS (rcl_qos_profile_rosout_default): reliable, transient local, 1000, 10 s."""


def offered_qos(topic: Topic) -> QoSProfile:
    """The QoS the graph's publisher of ``topic`` offers."""
    if topic.qos in QOS_BY_TOPIC:
        return qos_for(topic.qos)
    if topic.qos == "rosout":
        return QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=ROSOUT_DEPTH,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL,
            lifespan=Duration(seconds=ROSOUT_LIFESPAN_S),
            liveliness=LivelinessPolicy.AUTOMATIC,
        )
    return event_qos()  # /sim/perturbation and --topic extras: a reliable, volatile event stream


def recording_qos(offered: QoSProfile, depth: int) -> QoSProfile:
    """A subscription matching ``offered`` (same reliability and durability) with ``depth`` of history."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=max(offered.depth, depth),
        reliability=offered.reliability,
        durability=offered.durability,
        liveliness=offered.liveliness,
    )


def qos_dict(profile: QoSProfile) -> dict:
    """``profile`` in rosbag2's YAML shape (mcap_recording.qos_yaml)."""

    def duration(d: Duration) -> dict:
        sec, nsec = divmod(int(d.nanoseconds), 10**9)
        return {"sec": sec, "nsec": nsec}

    return {
        "history": profile.history.name.lower(),
        "depth": int(profile.depth),
        "reliability": profile.reliability.name.lower(),
        "durability": profile.durability.name.lower(),
        "deadline": duration(profile.deadline),
        "lifespan": duration(profile.lifespan),
        "liveliness": profile.liveliness.name.lower(),
        "liveliness_lease_duration": duration(profile.liveliness_lease_duration),
        "avoid_ros_namespace_conventions": bool(profile.avoid_ros_namespace_conventions),
    }


def message_class(type_name: str):
    """The Python class of ``pkg/msg/Type``."""
    package, _, name = type_name.partition("/msg/")
    try:
        return getattr(importlib.import_module(f"{package}.msg"), name)
    except (ImportError, AttributeError):
        raise ValueError(f"message type {type_name} is not installed") from None


class Recorder(Node):
    """Subscribes every topic of the graph (raw) and writes the messages into ``recording``."""

    def __init__(
        self, recording: McapRecording, extra: Sequence[tuple[str, str]] = (), depth: int = 100, **kwargs
    ) -> None:
        super().__init__("bresa_recorder", **kwargs)
        self.recording = recording
        names = TopicNames.declare(self)
        self.topics = [Topic(self.resolve_topic_name(t.name), t.type, t.qos) for t in graph_topics(names, extra)]
        for topic in self.topics:
            offered = offered_qos(topic)
            recording.add_topic(topic.name, topic.type, [qos_dict(offered)])
            self.create_subscription(
                message_class(topic.type),
                topic.name,
                partial(self._on_message, topic.name),
                recording_qos(offered, depth),
                raw=True,
            )

    def _on_message(self, topic: str, data: bytes, info) -> None:
        received, source = info.get("received_timestamp") or None, info.get("source_timestamp") or None
        self.recording.write(topic, data, received, source)


def _drain(executor: SingleThreadedExecutor, recording: McapRecording, limit_s: float = 1.0) -> None:
    """Take what the subscriptions still hold (received, not yet written) before closing."""
    deadline, idle = time.monotonic() + limit_s, 0
    while idle < 3 and time.monotonic() < deadline:
        before = sum(recording.counts.values())
        executor.spin_once(timeout_sec=0.01)
        idle = idle + 1 if sum(recording.counts.values()) == before else 0


def _parse(argv: Sequence[str]) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="record", description="Record every topic of the Bresa graph into MCAP.")
    p.add_argument("--out", type=Path, required=True, help="the MCAP file to write (must not exist)")
    p.add_argument(
        "--topic",
        dest="topics",
        action="append",
        default=[],
        metavar="NAME:TYPE",
        help="record one more topic, or change a known topic's type (e.g. /x:std_msgs/msg/String)",
    )
    p.add_argument("--depth", type=int, default=100, help="history depth of each subscription (default: 100)")
    p.add_argument(
        "--flush-interval",
        type=float,
        default=1.0,
        help="seconds between chunk flushes: what a crash may lose (default: 1)",
    )
    p.add_argument("--chunk-size", type=int, default=1 << 20, help="MCAP chunk size in bytes (default: 1 MiB)")
    args = p.parse_args(list(argv))
    extra = []
    for item in args.topics:
        name, sep, type_ = item.rpartition(":")
        if not sep or not name or not type_:
            p.error(f"--topic {item!r} is not NAME:TYPE")
        extra.append((name, type_))
    args.extra = extra
    if args.depth < 1 or not args.flush_interval > 0 or args.chunk_size < 1:
        p.error("--depth and --chunk-size must be >= 1 and --flush-interval > 0")
    if args.out.exists():
        p.error(f"{args.out} exists; remove it or record to another file")
    return args


def main(argv: Sequence[str] | None = None) -> int:
    from rclpy.signals import SignalHandlerOptions
    from rclpy.utilities import remove_ros_args

    argv = list(sys.argv[1:] if argv is None else argv)
    args = _parse(remove_ros_args(["record", *argv])[1:])
    stop: list[int] = []
    previous = {
        sig: signal.signal(sig, lambda signum, _frame: stop.append(signum)) for sig in (signal.SIGINT, signal.SIGTERM)
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    recording = McapRecording(args.out, chunk_size=args.chunk_size)
    context = rclpy.Context()
    node = None
    try:
        rclpy.init(args=["record", *argv], context=context, signal_handler_options=SignalHandlerOptions.NO)
        node = Recorder(recording, args.extra, args.depth, context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        node.get_logger().info(f"recording {len(node.topics)} topics to {args.out}")
        last_flush = time.monotonic()
        while not stop:
            executor.spin_once(timeout_sec=0.05)
            if time.monotonic() - last_flush >= args.flush_interval:
                recording.flush()
                last_flush = time.monotonic()
        _drain(executor, recording)
    finally:
        recording.close()
        if node is not None:
            node.destroy_node()
        shutdown_rclpy(context)
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    counts = {t: n for t, n in recording.counts.items() if n}
    print(f"recorded {sum(counts.values())} messages on {len(counts)} topics to {args.out}: {counts}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
