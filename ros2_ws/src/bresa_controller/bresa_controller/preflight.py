"""The checks of ``bresa preflight``, pure (no rclpy): what was measured on the live driver in, one verdict out.

``bresa_controller.preflight_node`` measures (the streams' stamps, names, frames and forces, the graph's
publishers and subscriptions with their QoS) and prints one line per check; each function here turns one
measurement into a ``Check``: PASS, FAIL or SKIP, what was measured, and for a FAIL the fix. The thresholds
are ``PreflightSettings``, read from the controller's own params file (``franka.yaml``) and the command line.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Collection, Sequence

import numpy as np

PASS, FAIL, SKIP = "PASS", "FAIL", "SKIP"
BROADCASTER_QOS = "franka_robot_state_broadcaster publishes its wrench topics QoS(1).best_effort()"
"""franka_ros2 ``franka_robot_state_broadcaster/src/franka_robot_state_broadcaster.cpp`` (``convenience_qos``)."""


@dataclass(frozen=True)
class Check:
    """One line of the pre-flight check."""

    name: str
    status: str
    """PASS, FAIL or SKIP (a check left out on request: it does not fail the run)."""
    measured: str
    """What was measured (or why nothing was)."""
    fix: str = ""
    """What to change, for a FAIL."""

    def line(self) -> str:
        text = f"{self.status} {self.name}: {self.measured}"
        return f"{text}; fix: {self.fix}" if self.status == FAIL and self.fix else text


@dataclass(frozen=True)
class Endpoint:
    """A publisher or a subscription on a topic, as the ROS graph reports it (or as a node will make it)."""

    node: str
    """The node's fully qualified name ("" for the one to be made)."""
    reliable: bool
    """RELIABLE, else BEST_EFFORT."""
    transient_local: bool = False
    """TRANSIENT_LOCAL durability, else VOLATILE."""
    type: str = ""
    """The message type, e.g. ``sensor_msgs/msg/JointState`` ("": not checked)."""


def incompatibility(writer: Endpoint, reader: Endpoint) -> str | None:
    """Why a DDS writer and reader of these QoS never match, or None when they match (the request-offered rules of
    reliability and durability; a best-effort reader takes a reliable writer's samples, a volatile reader a
    transient-local writer's)."""
    if reader.reliable and not writer.reliable:
        return "the publisher is best effort and the subscription reliable"
    if reader.transient_local and not writer.transient_local:
        return "the publisher is volatile and the subscription transient local"
    return None


def qos_name(endpoint: Endpoint) -> str:
    return (
        f"{'reliable' if endpoint.reliable else 'best effort'}{', transient local' if endpoint.transient_local else ''}"
    )


@dataclass(frozen=True)
class PreflightSettings:
    """What the check expects: the controller's topics, names and frames (its params file), and the thresholds."""

    joint_states: str
    """The topic the controller ticks on (``topics.joint_states``)."""
    wrench: str
    """``topics.wrench``."""
    effort_commands: str
    """Where the controller publishes its torques (``topics.effort_commands``: the torque guard's input)."""
    effort_topic: str
    """The effort controller's input (JointGroupEffortController's ``~/commands``), the guard's output."""
    joint_names: tuple[str, ...]
    wrench_best_effort: bool
    world_frames: tuple[str, ...]
    """The frame_ids the controller reads in world (base) axes ("" among them, as the controller has it)."""
    ft_frame: str
    """The URDF frame whose axes the controller reads a wrench of any other frame_id in."""
    max_state_age: float
    """The controller's: a joint state older than this (s) gets zero torque (0: no check)."""
    min_rate: float = 990.0
    """Hz: the least joint-state rate (the controller ticks once per message, at the driver's 1 kHz)."""
    min_wrench_rate: float = 990.0
    """Hz: the least wrench rate (the broadcaster's ``convenience_publish_rate`` is 1000 by default)."""
    max_clock_offset: float = 0.005
    """s: the largest median of (received - stamp) of the joint states."""
    push_force: float = 5.0
    """N: a change of the force by more than this is a push."""
    push_hold: float = 0.1
    """s: for at least this long."""
    push_timeout: float = 15.0
    """s: how long the person has to push."""

    def __post_init__(self) -> None:
        for name in ("min_rate", "min_wrench_rate", "max_clock_offset", "push_force", "push_hold", "push_timeout"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be > 0, got {value}")


# -- the streams: rate, names, frame, clock ----------------------------------------------------------------


def stream_rate(stamps_ns: Sequence[int], sequence: Sequence[int | None] = ()) -> tuple[float | None, str]:
    """(Hz, how) of a stream's publisher: the messages it sent from the first heard to the last (their publication
    sequence numbers, where the middleware gives them) over the span of their stamps, so that neither a reader that
    misses messages nor a publisher that runs late and catches up reads as a wrong rate; else 1 / the stamps' median
    spacing. None: fewer than 2 stamps; 0: the stamps do not advance."""
    if len(stamps_ns) < 2:
        return None, ""
    stamps = np.asarray(stamps_ns, dtype=np.int64)
    seq = list(sequence)
    if len(seq) == len(stamps) and all(isinstance(n, int) for n in seq) and np.all(np.diff(seq) > 0):
        span = int(stamps[-1] - stamps[0])
        return (1e9 * (seq[-1] - seq[0]) / span if span > 0 else 0.0), "its stamps and sequence numbers"
    spacing = float(np.median(np.diff(stamps)))
    return (1e9 / spacing if spacing > 0 else 0.0), "its stamps' median spacing"


def check_rate(
    name: str,
    topic: str,
    stamps_ns: Sequence[int],
    sequence: Sequence[int | None],
    heard_s: float,
    min_rate: float,
    fix: str,
) -> Check:
    """The stream's rate (``stream_rate``) against ``min_rate``; ``heard_s``: how long it was listened to."""
    n = len(stamps_ns)
    rate, how = stream_rate(stamps_ns, sequence)
    heard = f"{n / heard_s:.0f} messages/s heard" if heard_s > 0 else f"{n} messages heard"
    if rate is None:
        return Check(name, FAIL, f"{topic}: {n} message{'s' * (n != 1)} in {heard_s:.1f} s", _no_stream_fix(fix))
    if rate == 0.0:
        return Check(
            name,
            FAIL,
            f"{topic}: the stamps do not advance ({heard})",
            "the driver must stamp each message with the time of its measurement",
        )
    measured = f"{topic}: {rate:.0f} Hz by {how} (at least {min_rate:g}), {heard}"
    return Check(name, PASS, measured) if rate >= min_rate else Check(name, FAIL, measured, fix)


def _no_stream_fix(fix: str) -> str:
    return f"is the driver up, on this ROS_DOMAIN_ID and network? Else: {fix}"


def check_joint_names(topic: str, layouts: Collection[tuple[str, ...]], joint_names: Sequence[str]) -> Check:
    """Each name layout heard on ``topic`` holds every one of ``joint_names`` once (in any order, among others:
    the controller picks them by name)."""
    name = "joint names"
    if not layouts:
        return Check(name, FAIL, f"no joint state heard on {topic}", _no_stream_fix("see the joint-state rate"))
    for layout in sorted(layouts):
        missing = [j for j in joint_names if j not in layout]
        repeated = sorted({j for j in layout if layout.count(j) > 1})
        if missing or repeated:
            what = f"lacks {missing}" if missing else f"repeats {repeated}"
            return Check(
                name,
                FAIL,
                f"{topic} names {list(layout)}: {what} of joint_names",
                "set joint_names to the driver's names of the arm's 7 joints, base to flange (franka_ros2: "
                "<arm_id>_joint1..7, e.g. fr3_joint1); the controller rejects every joint state that lacks one",
            )
    return Check(name, PASS, f"{topic} names all of joint_names ({', '.join(joint_names)})")


def check_wrench_frame(topic: str, frames: Collection[str], world_frames: Collection[str], ft_frame: str) -> Check:
    """The wrench's frame_ids are each one the controller reads right: a world (base) frame, or ``ft_frame``."""
    name = "wrench frame"
    if not frames:
        return Check(name, FAIL, f"no wrench heard on {topic}", _no_stream_fix("see the wrench rate"))
    unknown = sorted(f for f in frames if f not in world_frames and f != ft_frame)
    if unknown:
        return Check(
            name,
            FAIL,
            f"{topic} frame_id {unknown[0]!r}: neither in world_frames nor ft_frame ({ft_frame!r}), so the "
            f"controller would read it in {ft_frame}'s axes",
            f"if it is the base's axes (the broadcaster's base-frame topic: the URDF's root link), add "
            f"{unknown[0]!r} to world_frames; if it is a sensor's, set ft_frame to the URDF frame of its axes",
        )
    how = ", ".join(f"{f!r} ({'world axes' if f in world_frames else 'ft_frame axes'})" for f in sorted(frames))
    return Check(name, PASS, f"{topic} frame_id {how}")


def check_clock(
    topic: str, stamps_ns: Sequence[int], received_ns: Sequence[int], max_offset: float, max_state_age: float
) -> Check:
    """This host's clock against the stamps: the median of (received - stamp), which the controller's
    ``max_state_age`` check sees (transport delay included)."""
    name = "clock offset"
    if len(stamps_ns) == 0:
        return Check(name, FAIL, f"no joint state heard on {topic}", _no_stream_fix("see the joint-state rate"))
    age = (np.asarray(received_ns, dtype=np.int64) - np.asarray(stamps_ns, dtype=np.int64)) * 1e-9
    median = float(np.median(age))
    stale = f", {np.mean(np.abs(age) > max_state_age):.0%} older than max_state_age" if max_state_age > 0 else ""
    side = "behind" if median >= 0 else "ahead of"
    measured = (
        f"{topic} stamps {abs(median) * 1e3:.1f} ms {side} this host's clock (median; at most "
        f"{max_offset * 1e3:g} ms){stale}"
    )
    if abs(median) <= max_offset:
        return Check(name, PASS, measured)
    return Check(
        name,
        FAIL,
        measured,
        "synchronise this host's clock with the robot PC's (chrony or PTP), or run the controller there: it "
        f"gives a joint state older than max_state_age ({max_state_age * 1e3:g} ms) zero torque",
    )


# -- the graph: who publishes and who subscribes, with which QoS --------------------------------------------


def check_publishers(name: str, topic: str, publishers: Sequence[Endpoint], reader: Endpoint, fix: str) -> Check:
    """``topic`` has one publisher, of ``reader``'s type, whose QoS matches the subscription the controller makes
    (``reader``): none, two (the controller would take both streams as one) or a mismatch fail."""
    wanted = f"the controller's subscription ({qos_name(reader)})"
    if not publishers:
        return Check(name, FAIL, f"no publisher on {topic}", _no_stream_fix(fix))
    nodes = ", ".join(p.node for p in publishers)
    if len(publishers) > 1:
        return Check(
            name,
            FAIL,
            f"{len(publishers)} publishers on {topic} ({nodes}): the controller would take their messages as one stream",
            "stop all but the driver's (a sim node, a bag player, a second driver)",
        )
    (pub,) = publishers
    if reader.type and pub.type != reader.type:
        return Check(name, FAIL, f"{pub.node} publishes {pub.type} on {topic}, not {reader.type}", fix)
    why = incompatibility(pub, reader)
    if why:
        return Check(name, FAIL, f"{pub.node} on {topic} is {qos_name(pub)}, {wanted}: {why}, they never match", fix)
    return Check(name, PASS, f"{pub.node} on {topic} ({qos_name(pub)}) matches {wanted}")


def check_subscribers(
    name: str, topic: str, subscribers: Sequence[Endpoint], writer: Endpoint, missing_fix: str
) -> Check:
    """A subscriber on ``topic`` of ``writer``'s type whose QoS ``writer`` (the publisher that commands it) matches."""
    if not subscribers:
        return Check(name, FAIL, f"no subscriber on {topic}", missing_fix)
    good = [s for s in subscribers if (not writer.type or s.type == writer.type) and incompatibility(writer, s) is None]
    if good:
        return Check(name, PASS, f"{', '.join(s.node for s in good)} subscribes to {topic} ({qos_name(good[0])})")
    sub = subscribers[0]
    why = (
        f"takes {sub.type}, not {writer.type}"
        if writer.type and sub.type != writer.type
        else f"is {qos_name(sub)} and the commands {qos_name(writer)}: {incompatibility(writer, sub)}"
    )
    return Check(
        name,
        FAIL,
        f"{sub.node} subscribes to {topic} but {why}, they never match",
        "the effort controller takes std_msgs/msg/Float64MultiArray, reliable or best effort, volatile",
    )


def check_torque_guard(settings: PreflightSettings, subscribers: Sequence[Endpoint], writer: Endpoint) -> Check:
    """The controller's torques go to the torque guard (not straight to the effort controller), and the guard, if up,
    takes them. A guard not up yet is a SKIP: ``bresa launch maze mode:=robot`` starts its own."""
    name = "torque guard"
    topic = settings.effort_commands
    if topic == settings.effort_topic:
        return Check(
            name,
            FAIL,
            f"topics.effort_commands is the effort controller's own input ({topic}): the torques would bypass the "
            "torque guard, and a dead or hung controller's last torque stay on the arm",
            "set topics.effort_commands: /bresa/torque_guard/commands (franka.yaml's) and run the torque guard "
            "beside the driver (docs/franka_ros2.md)",
        )
    if not subscribers:
        return Check(
            name,
            SKIP,
            f"no torque guard on {topic} yet: `bresa launch maze mode:=robot` starts one; a controller started by "
            "hand needs `ros2 run bresa_controller torque_guard` on the robot PC first",
        )
    return check_subscribers(name, topic, subscribers, writer, "")


# -- the sign: a push by hand --------------------------------------------------------------------------------


def push_prompt(frame: str, settings: PreflightSettings) -> str:
    """What the person is asked to do."""
    return (
        f"PUSH the peg by hand toward +x of the wrench's frame {frame!r} (the robot base's x for a world frame), "
        f"with more than {settings.push_force:g} N for at least {settings.push_hold:g} s, within "
        f"{settings.push_timeout:g} s"
    )


def find_push(
    times_s: Sequence[float], forces: np.ndarray, baseline: np.ndarray, threshold: float, hold_s: float
) -> np.ndarray | None:
    """The mean change of the force (3,) N over the first ``hold_s`` of the first stretch in which it stays more than
    ``threshold`` from ``baseline`` for at least ``hold_s`` (None: no such stretch). ``forces``: (n, 3), at
    ``times_s`` (n,), increasing."""
    t = np.asarray(times_s, dtype=np.float64)
    delta = np.asarray(forces, dtype=np.float64).reshape(-1, 3) - np.asarray(baseline, dtype=np.float64)
    pushed = np.linalg.norm(delta, axis=1) > threshold
    start = None
    for i in range(len(t)):
        if not pushed[i]:
            start = None
            continue
        if start is None:
            start = i
        if t[i] - t[start] >= hold_s:
            return delta[start : i + 1].mean(axis=0)
    return None


def check_sign(topic: str, push: np.ndarray | None, settings: PreflightSettings, skipped: bool = False) -> Check:
    """A push toward +x reads a positive x force: the force on the tool by the environment, as the sim has it and
    Q_risk was trained on. The opposite sign (the force the tool exerts) would be read mirrored by Q_risk, and
    the force limit, a magnitude, would not notice."""
    name = "wrench sign"
    if skipped:
        return Check(
            name,
            SKIP,
            "skipped (--skip-push): before dry_run: false, push the peg toward +x by hand and see the force's x go "
            f"positive on {topic}",
        )
    if push is None:
        return Check(
            name,
            FAIL,
            f"no push of more than {settings.push_force:g} N held {settings.push_hold:g} s on {topic} within "
            f"{settings.push_timeout:g} s",
            "push again, harder or longer (--push-force sets the threshold); --skip-push leaves the check out",
        )
    read = f"a push read [{', '.join(f'{v:+.1f}' for v in push)}] N"
    x, norm = float(push[0]), float(np.linalg.norm(push))
    if x >= 0.5 * norm:
        return Check(name, PASS, f"{read}: +x, the force on the tool (as the sim's and Q_risk's)")
    if x <= -0.5 * norm:
        return Check(
            name,
            FAIL,
            f"{read}: -x for a push toward +x, the force the tool exerts: Q_risk would read it mirrored",
            "the controller reads the force on the tool by the environment: negate the wrench before it reaches "
            "topics.wrench (a relay), then push again",
        )
    axis = "xyz"[int(np.argmax(np.abs(push)))]
    return Check(
        name,
        FAIL,
        f"{read}: mostly along {axis}, not x",
        "push along the frame's +x (for a world frame the base's x), then run again",
    )


def summary(checks: Sequence[Check]) -> str:
    counts = {s: sum(c.status == s for c in checks) for s in (PASS, FAIL, SKIP)}
    verdict = (
        "the driver offers what the params file expects"
        if not counts[FAIL]
        else "NOT ready: fix the FAIL lines and run again"
    )
    return f"preflight: {counts[PASS]} pass, {counts[FAIL]} fail, {counts[SKIP]} skipped: {verdict}"
