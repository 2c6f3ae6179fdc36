"""TopicNames from parameters, and the QoS profile of every topic."""

import pytest
from rclpy.qos import DurabilityPolicy, HistoryPolicy, ReliabilityPolicy

from bresa_msgs_py import topics
from bresa_msgs_py.qos import QOS_BY_TOPIC, clock_qos, critic_qos, event_qos, qos_for, sensor_qos
from bresa_msgs_py.topics import TopicNames


def test_defaults_are_the_module_constants():
    names = TopicNames()
    assert names.joint_states == topics.JOINT_STATES == "/joint_states"
    assert names.wrench == topics.WRENCH == "/ft_sensor/wrench"
    assert names.effort_commands == topics.EFFORT_COMMANDS
    assert (names.action, names.reflex, names.action_result, names.critic, names.clock) == (
        "/bresa/action",
        "/bresa/reflex",
        "/bresa/action_result",
        "/bresa/critic",
        "/clock",
    )
    assert names.parameters()["topics.joint_states"] == "/joint_states"
    assert len(names.parameters()) == len(TopicNames.keys()) == 8


def test_from_parameters_overrides_given_keys_only():
    names = TopicNames.from_parameters({"topics.joint_states": "/franka/joint_states", "wrench": "ft/wrench"})
    assert names.joint_states == "/franka/joint_states" and names.wrench == "ft/wrench"
    assert names.action == "/bresa/action"
    assert TopicNames.from_parameters({}) == TopicNames()
    assert TopicNames.from_parameters(names.parameters()) == names


@pytest.mark.parametrize(
    "params, match",
    [
        ({"topics.joint_state": "/js"}, "unknown topic parameter 'topics.joint_state'"),
        ({"odom": "/odom"}, "unknown topic parameter 'odom'"),
        ({"action": ""}, "topic topics.action is not a valid ROS topic name: ''"),
        ({"action": "/bresa//action"}, "not a valid ROS topic name"),
        ({"action": "/bresa/1action"}, "not a valid ROS topic name"),
        ({"action": 5}, "not a valid ROS topic name: 5"),
    ],
)
def test_from_parameters_rejects(params, match):
    with pytest.raises(ValueError, match=match):
        TopicNames.from_parameters(params)


def test_every_topic_has_a_profile():
    assert set(QOS_BY_TOPIC) == set(TopicNames.keys())
    with pytest.raises(KeyError, match="unknown topic 'odom'"):
        qos_for("odom")


@pytest.mark.parametrize("key", ["joint_states", "wrench", "effort_commands"])
def test_sensor_streams_are_reliable(key):
    q = qos_for(key)
    assert q.reliability == ReliabilityPolicy.RELIABLE
    assert q.history == HistoryPolicy.KEEP_LAST and 1 <= q.depth <= 10
    assert q.durability == DurabilityPolicy.VOLATILE


def test_event_critic_and_clock_profiles():
    for q in (qos_for("action"), qos_for("reflex"), qos_for("action_result"), event_qos()):
        assert (q.reliability, q.history, q.depth, q.durability) == (
            ReliabilityPolicy.RELIABLE,
            HistoryPolicy.KEEP_LAST,
            10,
            DurabilityPolicy.VOLATILE,
        )
    q = critic_qos()
    assert (q.reliability, q.depth, q.durability) == (ReliabilityPolicy.RELIABLE, 1, DurabilityPolicy.TRANSIENT_LOCAL)
    q = clock_qos()
    assert (q.reliability, q.history, q.depth) == (ReliabilityPolicy.RELIABLE, HistoryPolicy.KEEP_LAST, 1)


def test_sensor_depth_is_bounded():
    assert sensor_qos(10).depth == 10
    for depth in (0, 11, 2.0, True):
        with pytest.raises(ValueError, match="sensor depth must be an int in \\[1, 10\\]"):
            sensor_qos(depth)


def test_clock_publisher_serves_rclpy_time_source():
    from rclpy.qos import QoSCompatibility, QoSProfile, qos_check_compatible

    time_source_sub = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)  # rclpy/time_source.py
    # WARNING only because the time source leaves liveliness at system_default
    assert qos_check_compatible(clock_qos(), time_source_sub)[0] != QoSCompatibility.ERROR
    for make in (sensor_qos, event_qos, critic_qos, clock_qos):
        assert qos_check_compatible(make(), make()) == (QoSCompatibility.OK, "")
    best_effort_pub = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
    assert qos_check_compatible(best_effort_pub, sensor_qos())[0] == QoSCompatibility.ERROR
