"""The QoS profile of every topic of the graph.

- Sensor streams and effort commands (1 kHz): RELIABLE, KEEP_LAST ``SENSOR_DEPTH``, VOLATILE. In
  lockstep mode the simulator steps only once the controller has answered the last state, so one lost
  sample stalls the graph; BEST_EFFORT (the usual sensor QoS) may lose it. A reliable writer resends a
  sample until it is acknowledged or replaced, and lockstep has at most one sample per topic in flight,
  so depth 1 loses nothing there; free-running, it hands a slow reader the newest state, not a backlog.
  A sensor's driver that publishes BEST_EFFORT (ROS 2's sensor-data QoS) matches no RELIABLE reader:
  ``sensor_qos(best_effort=True)`` (the controller's ``wrench_best_effort``) reads such a topic.
- Events (action, reflex, action result): RELIABLE, KEEP_LAST 10, VOLATILE: each one matters, and 10
  covers a burst (a reflex and a result per action) while the reader is busy.
- Critic: RELIABLE, TRANSIENT_LOCAL, KEEP_LAST 1: a controller that starts after the agent still gets
  the latest Q_risk checkpoint. Latching needs TRANSIENT_LOCAL on both ends: subscribe with this too.
- Clock: RELIABLE, KEEP_LAST 1, VOLATILE. rclpy's TimeSource subscribes BEST_EFFORT depth 1, which a
  reliable publisher also serves; a reliable subscriber would not match a best-effort publisher.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from rclpy.qos import QoSProfile

SENSOR_DEPTH = 1
EVENT_DEPTH = 10


def _profile(depth: int, transient_local: bool = False, best_effort: bool = False) -> "QoSProfile":
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.BEST_EFFORT if best_effort else ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if transient_local else DurabilityPolicy.VOLATILE,
        liveliness=LivelinessPolicy.AUTOMATIC,  # explicit, so that compatibility checks are definite
    )


def sensor_qos(depth: int = SENSOR_DEPTH, best_effort: bool = False) -> "QoSProfile":
    """/joint_states, /ft_sensor/wrench and the effort commands; ``depth`` in [1, 10]; ``best_effort``: a
    reader of a best-effort publisher (it takes a reliable one's samples too, without their resends)."""
    if isinstance(depth, bool) or not isinstance(depth, int) or not 1 <= depth <= 10:
        raise ValueError(f"sensor depth must be an int in [1, 10], got {depth!r}")
    return _profile(depth, best_effort=best_effort)


def stream_qos(reliable: bool, depth: int) -> "QoSProfile":
    """A driver's stream as its source declares it (``bresa_sim.driver_profiles``): RELIABLE or BEST_EFFORT,
    KEEP_LAST ``depth`` in [1, 10], VOLATILE (franka_robot_state_broadcaster's wrench: ``(False, 1)``)."""
    if isinstance(depth, bool) or not isinstance(depth, int) or not 1 <= depth <= 10:
        raise ValueError(f"stream depth must be an int in [1, 10], got {depth!r}")
    return _profile(depth, best_effort=not reliable)


def probe_qos(depth: int = 100) -> "QoSProfile":
    """A reader that hears a topic's publishers whatever their reliability (BEST_EFFORT takes a reliable one's
    samples too) and keeps ``depth`` samples while it is busy: ``bresa preflight``'s, which measures a driver's
    streams; not a reader the controller makes (it subscribes with ``sensor_qos``)."""
    if isinstance(depth, bool) or not isinstance(depth, int) or not 1 <= depth <= 1000:
        raise ValueError(f"probe depth must be an int in [1, 1000], got {depth!r}")
    return _profile(depth, best_effort=True)


def event_qos() -> "QoSProfile":
    """/bresa/action, /bresa/reflex and /bresa/action_result."""
    return _profile(EVENT_DEPTH)


def critic_qos() -> "QoSProfile":
    """/bresa/critic, latched for late joiners (publisher and subscriber alike)."""
    return _profile(1, transient_local=True)


def clock_qos() -> "QoSProfile":
    """/clock, as published by the simulator."""
    return _profile(1)


QOS_BY_TOPIC = {  # keyed by the fields of topics.TopicNames
    "joint_states": sensor_qos,
    "wrench": sensor_qos,
    "effort_commands": sensor_qos,
    "action": event_qos,
    "reflex": event_qos,
    "action_result": event_qos,
    "critic": critic_qos,
    "clock": clock_qos,
}


def qos_for(topic: str) -> "QoSProfile":
    """The profile of the topic named ``topic`` by its TopicNames field (e.g. ``"joint_states"``)."""
    if topic not in QOS_BY_TOPIC:
        raise KeyError(f"unknown topic {topic!r}; known: {sorted(QOS_BY_TOPIC)}")
    return QOS_BY_TOPIC[topic]()
