"""``bresa preflight --params-file franka.yaml``: check the live driver against the controller's params file.

Run it before ``dry_run: false``, with the driver up (franka_ros2's franka.launch.py and the effort controller).
It reads the params file as the controller does (the ``/bresa_controller`` section, the controller's defaults
for the rest, a bad value is exit 2), listens to the driver for ``--sample-time`` seconds and prints one line
per check, PASS, FAIL or SKIP, with what it measured and, for a FAIL, the fix:

- joint-state rate: the publisher's rate on ``topics.joint_states`` (at least ``--min-rate``, 990 Hz: the controller
  ticks once per message; franka_ros2's 1 kHz stream is ``/franka/joint_states``, ``/joint_states`` is a 30 Hz
  merge);
- joint names: every one of ``joint_names`` in the joint states;
- joint-state QoS: one publisher, matched by the controller's reliable subscription;
- wrench rate, wrench frame (a ``world_frames`` entry or ``ft_frame``), wrench QoS (against the subscription
  ``wrench_best_effort`` makes; franka_robot_state_broadcaster publishes best effort);
- wrench sign: a guided push by hand toward +x must read a positive x force (``--skip-push`` leaves it out and
  says so);
- effort controller: a subscriber on ``--effort-topic`` (JointGroupEffortController's input) that the torque
  guard's commands match; torque guard: the controller's torques go to the guard, not past it (a guard not up
  yet is a SKIP: ``bresa launch maze mode:=robot`` starts one);
- clock offset: the joint states' stamps against this host's clock (``--max-clock-offset``, default half of
  ``max_state_age``).

Exit code 0 when no check fails, 1 when one does, 2 for bad input (no such file, a bad parameter), 130 on
Ctrl-C. The checks themselves are ``bresa_controller.preflight``'s.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Sequence

import numpy as np
import rclpy
from geometry_msgs.msg import WrenchStamped
from rclpy.exceptions import NameValidationException, ParameterException
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter, parameter_dict_from_yaml_file
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState as JointStateMsg

from bresa_controller import preflight as pf
from bresa_controller.controller_parameters import declare_parameters
from bresa_controller.torque_guard_node import OUTPUT_TOPIC
from bresa_msgs_py import cdr
from bresa_msgs_py.contract import ContractError
from bresa_msgs_py.parameters import undeclared_overrides
from bresa_msgs_py.qos import probe_qos, sensor_qos
from bresa_msgs_py.shutdown import shutdown_rclpy
from bresa_msgs_py.topics import TopicNames

PROG = "bresa preflight"
CONTROLLER_NODE = "bresa_controller"
JOINT_STATE_TYPE = "sensor_msgs/msg/JointState"
WRENCH_TYPE = "geometry_msgs/msg/WrenchStamped"
COMMAND_TYPE = "std_msgs/msg/Float64MultiArray"


class BadInput(Exception):
    """A params file or option that cannot be checked against: exit 2."""


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=PROG, description=__doc__.split("\n\n")[0])
    p.add_argument("--params-file", required=True, help="the controller's params file (e.g. franka.yaml)")
    p.add_argument("--sample-time", type=float, default=2.0, help="seconds of listening to the streams (2)")
    p.add_argument(
        "--discovery-timeout",
        type=float,
        default=10.0,
        help="seconds from the start to wait for the first messages and for the subscribers to show (10)",
    )
    p.add_argument("--min-rate", type=float, default=990.0, help="Hz: the least joint-state rate (990)")
    p.add_argument("--min-wrench-rate", type=float, default=990.0, help="Hz: the least wrench rate (990)")
    p.add_argument(
        "--max-clock-offset",
        type=float,
        default=None,
        help="s: the largest joint-state stamp offset from this host's clock (half of max_state_age, or 0.005)",
    )
    p.add_argument(
        "--effort-topic", default=OUTPUT_TOPIC, help=f"the effort controller's command topic ({OUTPUT_TOPIC})"
    )
    p.add_argument("--skip-push", action="store_true", help="leave out the push-by-hand sign test (automated runs)")
    p.add_argument("--push-force", type=float, default=5.0, help="N: the force change that is a push (5)")
    p.add_argument("--push-hold", type=float, default=0.1, help="s: how long the push must last (0.1)")
    p.add_argument("--push-timeout", type=float, default=15.0, help="s: how long to wait for the push (15)")
    return p


def parse_args(argv: Sequence[str]) -> argparse.Namespace:
    p = parser()
    args = p.parse_args(argv)
    if not (args.sample_time > 0 and args.discovery_timeout >= 0):
        p.error("--sample-time must be > 0 and --discovery-timeout >= 0")
    return args


# -- the params file, read as the controller reads it ---------------------------------------------------------


def controller_overrides(path: str) -> list[Parameter]:
    """The values a controller node named ``bresa_controller`` takes from ``path``: its section (with or without
    the leading slash) over the ``/**`` one, or the ``/**`` one alone."""
    if not Path(path).is_file():
        raise BadInput(f"no params file {path}")
    last: Exception | None = None
    for sections in ([f"/{CONTROLLER_NODE}"], [CONTROLLER_NODE], ["/**"]):
        try:
            found = parameter_dict_from_yaml_file(path, use_wildcard=True, target_nodes=sections)
        except RuntimeError as exc:  # (no such section, or one without ros__parameters)
            last = exc
            continue
        except Exception as exc:  # a YAML error, a value rclpy cannot hold
            raise BadInput(f"{path} is not a ROS params file: {' '.join(str(exc).split())}") from None
        return [Parameter.from_parameter_msg(msg) for msg in found.values()]
    raise BadInput(f"{path} has no /{CONTROLLER_NODE} (or /**) section of ros__parameters ({str(last).strip()})")


def read_settings(node: Node, args: argparse.Namespace) -> pf.PreflightSettings:
    """The controller's parameters on ``node`` (declared with the controller's defaults) and the options."""
    prm = declare_parameters(node)
    topics = TopicNames.declare(node)
    unknown = undeclared_overrides(node)
    if unknown:
        raise BadInput(f"unknown parameter(s) of the controller in {args.params_file}: {', '.join(unknown)}")
    max_offset = args.max_clock_offset
    if max_offset is None:
        max_offset = prm.max_state_age / 2 if prm.max_state_age > 0 else 0.005
    return pf.PreflightSettings(
        joint_states=node.resolve_topic_name(topics.joint_states),
        wrench=node.resolve_topic_name(topics.wrench),
        effort_commands=node.resolve_topic_name(topics.effort_commands),
        effort_topic=node.resolve_topic_name(args.effort_topic),
        joint_names=prm.joint_names,
        wrench_best_effort=prm.wrench_best_effort,
        world_frames=prm.world_frames,
        ft_frame=prm.ft_frame,
        max_state_age=prm.max_state_age,
        min_rate=args.min_rate,
        min_wrench_rate=args.min_wrench_rate,
        max_clock_offset=max_offset,
        push_force=args.push_force,
        push_hold=args.push_hold,
        push_timeout=args.push_timeout,
    )


# -- listening -----------------------------------------------------------------------------------------------


class Streams:
    """The joint states and wrenches heard: stamps, when they came (the middleware's reception time, this host's
    clock), names, frame_ids, forces."""

    def __init__(self, node: Node, settings: pf.PreflightSettings) -> None:
        self.joint_stamps: list[int] = []
        self.joint_received: list[int] = []
        self.joint_sequence: list[int | None] = []
        self.layouts: set[tuple[str, ...]] = set()
        self.wrench_stamps: list[int] = []
        self.wrench_sequence: list[int | None] = []
        self.forces: list[np.ndarray] = []
        self.frames: set[str] = set()
        # best effort with a deep queue: hears reliable and best-effort publishers alike, so that a QoS that the
        # controller's subscription would not match still shows its rate (and the QoS line says the mismatch)
        node.create_subscription(JointStateMsg, settings.joint_states, self._on_joint_state, probe_qos(), raw=True)
        node.create_subscription(WrenchStamped, settings.wrench, self._on_wrench, probe_qos(), raw=True)

    def clear(self) -> None:
        for samples in (
            self.joint_stamps,
            self.joint_received,
            self.joint_sequence,
            self.wrench_stamps,
            self.wrench_sequence,
            self.forces,
        ):
            samples.clear()

    def _on_joint_state(self, data: bytes, info) -> None:
        try:
            stamp, names, *_ = cdr.read_joint_state(data)
        except ContractError:  # (not one on a JointState topic: the types must match for a message to come)
            return
        self.joint_stamps.append(stamp)
        self.joint_received.append(_received_ns(info))
        self.joint_sequence.append(_sequence(info))
        self.layouts.add(names)

    def _on_wrench(self, data: bytes, info) -> None:
        try:
            stamp, frame, wrench = cdr.read_wrench(data)
        except ContractError:
            return
        self.wrench_stamps.append(stamp)
        self.wrench_sequence.append(_sequence(info))
        self.forces.append(wrench[:3])
        self.frames.add(frame)


def _received_ns(info) -> int:
    """When the middleware received the message (this host's clock), else now."""
    received = info.get("received_timestamp", 0) if isinstance(info, dict) else 0
    return int(received) or time.time_ns()


def _sequence(info) -> int | None:
    """The publisher's sequence number of the message (None: the middleware gives none)."""
    number = info.get("publication_sequence_number") if isinstance(info, dict) else None
    return int(number) if isinstance(number, int) and number > 0 else None


UNKNOWN_NODE = "_NODE_NAME_UNKNOWN_"
"""The node name rmw reports for an endpoint whose participant's node names have not been discovered yet."""


def spin_for(executor: SingleThreadedExecutor, seconds: float, until=None) -> None:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline and not (until is not None and until()):
        executor.spin_once(timeout_sec=min(0.01, max(0.0, deadline - time.monotonic())))


def endpoints(infos, own: str) -> list[pf.Endpoint]:
    """The graph's TopicEndpointInfo as ``Endpoint`` records, less this node's own."""
    out = []
    for info in infos:
        name = f"{info.node_namespace.rstrip('/')}/{info.node_name}"
        if name == own:
            continue
        qos = info.qos_profile
        out.append(
            pf.Endpoint(
                node=name,
                reliable=qos.reliability == ReliabilityPolicy.RELIABLE,
                transient_local=qos.durability == DurabilityPolicy.TRANSIENT_LOCAL,
                type=info.topic_type,
            )
        )
    return out


def as_endpoint(qos, msg_type: str) -> pf.Endpoint:
    """An endpoint the controller or the guard will make, with ``qos`` (an rclpy QoSProfile)."""
    return pf.Endpoint(
        node="",
        reliable=qos.reliability == ReliabilityPolicy.RELIABLE,
        transient_local=qos.durability == DurabilityPolicy.TRANSIENT_LOCAL,
        type=msg_type,
    )


# -- the checks ----------------------------------------------------------------------------------------------


def stream_checks(s: pf.PreflightSettings, streams: Streams, heard_s: float) -> list[pf.Check]:
    return [
        pf.check_rate(
            "joint-state rate",
            s.joint_states,
            streams.joint_stamps,
            streams.joint_sequence,
            heard_s,
            s.min_rate,
            "point topics.joint_states at the 1 kHz joint_state_broadcaster's topic (franka_ros2: "
            "/franka/joint_states; /joint_states is joint_state_publisher's 30 Hz merge)",
        ),
        pf.check_joint_names(s.joint_states, streams.layouts, s.joint_names),
        pf.check_rate(
            "wrench rate",
            s.wrench,
            streams.wrench_stamps,
            streams.wrench_sequence,
            heard_s,
            s.min_wrench_rate,
            "franka_robot_state_broadcaster: convenience_publish_rate 1000 and a user allowed SCHED_FIFO (else it "
            "coalesces frames); a wrist sensor: its driver's rate, or --min-wrench-rate for a slower one",
        ),
        pf.check_wrench_frame(s.wrench, streams.frames, s.world_frames, s.ft_frame),
        pf.check_clock(
            s.joint_states, streams.joint_stamps, streams.joint_received, s.max_clock_offset, s.max_state_age
        ),
    ]


def subscriptions(node: Node, executor: SingleThreadedExecutor, topics: Sequence[str], until: float) -> list[list]:
    """The subscriptions on each of ``topics``, waiting until each has one or the monotonic time ``until``. A
    subscription sends nothing to be heard by, and the middleware may learn of a participant that started just
    before this one only at its next announcement (on loopback discovery, seconds later); a publisher is
    discovered by then, its messages having come. Each endpoint's node name is waited for too: the endpoint may
    be known before its participant's node names are (rmw's ``_NODE_NAME_UNKNOWN_``)."""
    while True:
        found = [node.get_subscriptions_info_by_topic(topic) for topic in topics]
        named = all(info.node_name != UNKNOWN_NODE for infos in found for info in infos)
        if (all(found) and named) or time.monotonic() >= until:
            return found
        spin_for(executor, 0.1)


def graph_checks(node: Node, executor: SingleThreadedExecutor, s: pf.PreflightSettings, until: float) -> list[pf.Check]:
    own = node.get_fully_qualified_name()
    command = as_endpoint(sensor_qos(), COMMAND_TYPE)  # the controller's and the guard's publishers
    effort, guard = subscriptions(node, executor, (s.effort_topic, s.effort_commands), until)
    return [
        pf.check_publishers(
            "joint-state QoS",
            s.joint_states,
            endpoints(node.get_publishers_info_by_topic(s.joint_states), own),
            as_endpoint(sensor_qos(), JOINT_STATE_TYPE),
            "the controller subscribes reliable: the driver's joint_state_broadcaster publishes so",
        ),
        pf.check_publishers(
            "wrench QoS",
            s.wrench,
            endpoints(node.get_publishers_info_by_topic(s.wrench), own),
            as_endpoint(sensor_qos(best_effort=s.wrench_best_effort), WRENCH_TYPE),
            f"set wrench_best_effort: true ({pf.BROADCASTER_QOS}; a reliable subscription never matches it), "
            "or to a wrist sensor driver's QoS",
        ),
        pf.check_subscribers(
            "effort controller",
            s.effort_topic,
            endpoints(effort, own),
            command,
            "spawn it: ros2 run controller_manager spawner joint_group_effort_controller (its entry in "
            "franka_bringup's controllers.yaml: bresa_controller/config/franka_ros2_controllers.yaml); another "
            "name: --effort-topic /<name>/commands",
        ),
        pf.check_torque_guard(s, endpoints(guard, own), command),
    ]


def sign_check(executor: SingleThreadedExecutor, s: pf.PreflightSettings, streams: Streams, skip: bool) -> pf.Check:
    """The guided push: the prompt, then the wrenches until a push is seen or ``push_timeout`` has passed."""
    if skip:
        return pf.check_sign(s.wrench, None, s, skipped=True)
    if not streams.forces:
        return pf.Check("wrench sign", pf.FAIL, f"no wrench heard on {s.wrench}", "see the wrench rate")
    baseline = np.mean(streams.forces, axis=0)
    frame = sorted(streams.frames)[0]
    streams.clear()
    print(pf.push_prompt(frame, s), flush=True)
    found: list[np.ndarray] = []

    def pushed() -> bool:  # on the stamps' time, the measurements' (a busy reader takes them in bursts)
        stamps = np.asarray(streams.wrench_stamps, dtype=np.int64)
        if len(stamps) and (stamps[-1] - stamps[0]) * 1e-9 >= s.push_hold:
            times = (stamps - stamps[0]) * 1e-9
            push = pf.find_push(times, np.array(streams.forces), baseline, s.push_force, s.push_hold)
            if push is not None:
                found.append(push)
        return bool(found)

    deadline = time.monotonic() + s.push_timeout
    while time.monotonic() < deadline and not pushed():
        spin_for(executor, 0.05)
    return pf.check_sign(s.wrench, found[0] if found else None, s)


def run(node: Node, args: argparse.Namespace) -> int:
    settings = read_settings(node, args)
    streams = Streams(node, settings)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        print(
            f"preflight of {args.params_file}: listening to {settings.joint_states} and {settings.wrench} "
            f"for {args.sample_time:g} s",
            flush=True,
        )
        up = time.monotonic()
        spin_for(executor, args.discovery_timeout, until=lambda: bool(streams.joint_stamps and streams.wrench_stamps))
        streams.clear()
        started = time.monotonic()
        spin_for(executor, args.sample_time)
        checks = stream_checks(settings, streams, time.monotonic() - started)
        checks += graph_checks(node, executor, settings, until=up + args.discovery_timeout)
        for check in checks:
            print(check.line(), flush=True)
        sign = sign_check(executor, settings, streams, args.skip_push)
        print(sign.line(), flush=True)
        checks.append(sign)
        print(pf.summary(checks), flush=True)
        return 1 if any(c.status == pf.FAIL for c in checks) else 0
    finally:
        executor.shutdown(timeout_sec=1.0)


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    ros_args = argv[argv.index("--ros-args") :] if "--ros-args" in argv else []
    args = parse_args(argv[: len(argv) - len(ros_args)])
    node = None
    try:
        overrides = controller_overrides(args.params_file)
        # Python's own SIGINT handler: a KeyboardInterrupt between two short spins (rclpy's would shut the
        # context down under the executor)
        rclpy.init(args=[PROG, *ros_args], signal_handler_options=SignalHandlerOptions.NO)
        node = Node("bresa_preflight", parameter_overrides=overrides)
        return run(node, args)
    except (BadInput, ValueError, ParameterException, NameValidationException) as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
    finally:
        if node is not None:
            node.destroy_node()
        shutdown_rclpy()


if __name__ == "__main__":
    raise SystemExit(main())
