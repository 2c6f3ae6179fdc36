"""One real exchange over Fast DDS: a publisher in another process, a subscriber here, the contract's QoS.

The publisher latches a CriticUpdate before any subscriber exists, waits for the action subscriber,
then sends one ActionCommand; the subscriber must receive the command intact and, joining late, the
critic update (TRANSIENT_LOCAL).
"""

import os
import subprocess
import sys
import textwrap
import time

import numpy as np

from ros_domains import ros_domain

DOMAIN_ID = ros_domain(1)
TOPICS = {"topics.action": "/pubsub_test/action", "topics.critic": "/pubsub_test/critic"}

PUBLISHER = textwrap.dedent("""
    import sys, time
    import rclpy
    from rclpy.node import Node
    from bresa_msgs_py.events import ActionCommand, CriticUpdate
    from bresa_msgs_py.qos import critic_qos, event_qos
    from bresa_msgs_py.topics import TopicNames, message_type

    rclpy.init()
    node = Node("contract_test_publisher")
    names = TopicNames.from_parameters(dict(arg.split("=", 1) for arg in sys.argv[1:]))
    critic = node.create_publisher(message_type("critic"), names.critic, critic_qos())
    critic.publish(CriticUpdate("/tmp/q_risk_v3.pt", 3).to_msg())
    action = node.create_publisher(message_type("action"), names.action, event_qos())
    deadline = time.monotonic() + 8.0
    while action.get_subscription_count() < 1 and time.monotonic() < deadline:
        time.sleep(0.01)
    action.publish(ActionCommand(12, [0.021, -0.0125], 350.0, 875.5, True).to_msg())
    print("published", flush=True)
    sys.stdin.read()  # stay alive (the reliable writer keeps resending) until the test closes stdin
    node.destroy_node()
    rclpy.shutdown()
""")


def spin_until(executor, done, timeout):
    deadline = time.monotonic() + timeout
    while not done() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.02)
    return done()


def test_action_command_crosses_processes_intact(monkeypatch):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    from bresa_msgs_py.events import ActionCommand, CriticUpdate
    from bresa_msgs_py.qos import critic_qos, event_qos
    from bresa_msgs_py.topics import TopicNames, message_type

    env = {
        "ROS_DOMAIN_ID": DOMAIN_ID,
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
        "RMW_IMPLEMENTATION": "rmw_fastrtps_cpp",
    }
    for key, value in env.items():
        monkeypatch.setenv(key, value)
    context = rclpy.Context()
    rclpy.init(context=context)
    publisher = None
    try:
        overrides = [rclpy.parameter.Parameter(k, value=v) for k, v in TOPICS.items()]
        node = Node("contract_test_subscriber", context=context, parameter_overrides=overrides)
        names = TopicNames.declare(node)
        assert (names.action, names.critic) == (TOPICS["topics.action"], TOPICS["topics.critic"])
        assert names.joint_states == "/joint_states"  # not overridden: the default
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        actions, critics = [], []
        node.create_subscription(
            message_type("action"), names.action, lambda m: actions.append(ActionCommand.from_msg(m)), event_qos()
        )

        publisher = subprocess.Popen(
            [sys.executable, "-c", PUBLISHER, *(f"{k}={v}" for k, v in TOPICS.items())],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env={**os.environ, **env, "PYTHONPATH": os.pathsep.join(sys.path)},
        )
        assert spin_until(executor, lambda: actions or publisher.poll() is not None, 8.0), "no ActionCommand"
        assert publisher.poll() is None, publisher.communicate()[1]
        # join the critic topic late: TRANSIENT_LOCAL must hand over the update published before
        node.create_subscription(
            message_type("critic"), names.critic, lambda m: critics.append(CriticUpdate.from_msg(m)), critic_qos()
        )
        assert spin_until(executor, lambda: critics, 5.0), "late joiner missed the latched CriticUpdate"
    finally:
        if publisher is not None:
            try:
                out, err = publisher.communicate(input="", timeout=10)
            except subprocess.TimeoutExpired:
                publisher.kill()
                out, err = publisher.communicate()
        rclpy.shutdown(context=context)

    assert publisher.returncode == 0, err
    assert out.strip() == "published"
    assert len(actions) == 1
    got = actions[0]
    assert (got.seq, got.K1, got.K2, got.recovery) == (12, 350.0, 875.5, True)
    np.testing.assert_array_equal(got.dp, [0.021, -0.0125])
    assert got == ActionCommand(12, [0.021, -0.0125], 350.0, 875.5, True)
    assert critics == [CriticUpdate("/tmp/q_risk_v3.pt", 3)]
