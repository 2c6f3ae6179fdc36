"""The hot loop: its subscriptions' callbacks run in the spinning thread, in creation order, without an
executor; ``wake`` from another thread ends a wait; a shut-down context ends ``spin``; its node is hidden."""

import os
import threading
import time

from ros_domains import ros_domain

DOMAIN_ID = ros_domain(2)


def test_hot_loop_dispatches_wakes_and_stops():
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ["ROS_DOMAIN_ID"] = DOMAIN_ID
    import rclpy
    from rclpy.node import Node
    from std_msgs.msg import Float64MultiArray, String

    from bresa_msgs_py.hot_loop import HotLoop
    from bresa_msgs_py.qos import sensor_qos

    context = rclpy.Context()
    # as a launcher starts a node: renamed, and a topic remapped; the remap reaches the hot loop's node,
    # the rename does not (it would give two nodes one name)
    rclpy.init(context=context, args=["--ros-args", "-r", "__node:=owner", "-r", "/hot_test/remapped:=/hot_test/a"])
    owner = Node("unnamed", context=context)
    talker = Node("talker", context=context, use_global_arguments=False)
    hot = HotLoop(owner)
    got, threads = [], set()
    hot.create_subscription(
        String,
        "/hot_test/remapped",
        lambda m: (got.append(("a", m.data)), threads.add(threading.get_ident())),
        sensor_qos(),
    )
    hot.create_subscription(Float64MultiArray, "/hot_test/b", lambda m: got.append(("b", list(m.data))), sensor_qos())
    pub_a = talker.create_publisher(String, "/hot_test/a", sensor_qos())
    pub_b = talker.create_publisher(Float64MultiArray, "/hot_test/b", sensor_qos())
    try:
        assert owner.get_name() == "owner"
        assert hot.node.get_name() == "_owner_hot"  # hidden: ros2 node list leaves out names with a leading _
        deadline = time.monotonic() + 10
        while pub_a.get_subscription_count() < 1 or pub_b.get_subscription_count() < 1:
            assert time.monotonic() < deadline
            time.sleep(0.01)
        assert hot.spin_once(0.0) == 0  # nothing sent yet: a poll returns at once
        b = Float64MultiArray()
        b.data = [1.0, 2.0]
        pub_b.publish(b)
        pub_a.publish(String(data="x"))
        while len(got) < 2:
            assert time.monotonic() < deadline
            hot.spin_once(0.1)
        assert got == [("a", "x"), ("b", [1.0, 2.0])]  # one wake-up hands out in creation order
        assert threads == {threading.get_ident()}
        # wake() from another thread ends a long wait early
        threading.Timer(0.2, hot.wake).start()
        t0 = time.monotonic()
        assert hot.spin_once(5.0) == 0
        assert time.monotonic() - t0 < 2.0
        # spin() calls after_wait and ends when the context shuts down
        calls = []
        threading.Timer(0.3, context.try_shutdown).start()
        hot.spin(after_wait=lambda: calls.append(1), timeout_s=0.05)
        assert calls and not context.ok()
        assert hot.spin_once(1.0) == 0
    finally:
        hot.destroy()
        talker.destroy_node()
        owner.destroy_node()
        context.try_shutdown()
