"""The slow side of every node: callbacks run on the executor's own thread until ``stop``; a failure caused
by the shutdown ends a loop quietly, a real one is raised by ``quiet_on_shutdown``, and in an executor
thread's callback it is logged and the thread goes on."""

import os
import threading
import time

import pytest

from ros_domains import ros_domain

DOMAIN_ID = ros_domain(3)


def _rclpy():
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ["ROS_DOMAIN_ID"] = DOMAIN_ID
    import rclpy

    return rclpy


def test_quiet_on_shutdown_tells_the_shutdown_from_an_error():
    rclpy = _rclpy()
    from bresa_msgs_py.shutdown import quiet_on_shutdown

    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        with quiet_on_shutdown(context):
            raise KeyboardInterrupt  # Ctrl-C in the loop: the end of the node, quietly
        with pytest.raises(RuntimeError, match="a real error"):
            with quiet_on_shutdown(context):
                raise RuntimeError("a real error")  # the context is up: nobody is shutting down
        with quiet_on_shutdown(context, closing=lambda: True):
            raise RuntimeError("the owner is closing")
    finally:
        context.try_shutdown()
    with quiet_on_shutdown(context):
        raise RuntimeError("publisher's context is invalid")  # what a publish raises after the shutdown


def test_executor_thread_spins_callbacks_off_the_main_thread_until_stopped(monkeypatch):
    rclpy = _rclpy()
    from rclpy.node import Node
    from std_msgs.msg import String

    from bresa_msgs_py.executor_thread import ExecutorThread
    from bresa_msgs_py.qos import event_qos

    context = rclpy.Context()
    rclpy.init(context=context)
    node = Node("slow_side", context=context)
    talker = Node("talker", context=context)
    got, threads = [], set()

    def on_msg(msg):
        if msg.data == "fail":
            raise ValueError("a callback bug")
        got.append(msg.data)
        threads.add(threading.get_ident())

    node.create_subscription(String, "/executor_thread_test", on_msg, event_qos())
    pub = talker.create_publisher(String, "/executor_thread_test", event_qos())
    crashed = []
    monkeypatch.setattr(threading, "excepthook", lambda args: crashed.append(args.exc_value))
    slow = ExecutorThread(node, context=context).start()
    try:
        deadline = time.monotonic() + 10.0
        while not got and time.monotonic() < deadline:
            pub.publish(String(data="hello"))
            time.sleep(0.05)
        assert got and threads and threading.get_ident() not in threads
        # an error in a callback is logged and the executor goes on: the node's other callbacks (a
        # controller's services and critic updates) must not die with it
        logged = []
        monkeypatch.setattr(slow._node, "get_logger", lambda: type("L", (), {"error": logged.append})())
        pub.publish(String(data="fail"))
        deadline = time.monotonic() + 5.0
        while not logged and time.monotonic() < deadline:
            time.sleep(0.02)
        assert len(logged) == 1 and "a callback failed, the executor goes on: ValueError: a callback bug" in logged[0]
        assert "Traceback" in logged[0] and "on_msg" in logged[0]
        n = len(got)
        deadline = time.monotonic() + 10.0
        while len(got) == n and time.monotonic() < deadline:
            pub.publish(String(data="after"))
            time.sleep(0.05)
        assert got[-1] == "after" and slow._thread.is_alive() and not crashed
    finally:
        slow.stop()
        assert not slow._thread.is_alive()
        talker.destroy_node()
        node.destroy_node()
        context.try_shutdown()


def test_executor_thread_stops_quietly_while_waiting(monkeypatch):
    rclpy = _rclpy()
    from rclpy.node import Node

    from bresa_msgs_py.executor_thread import ExecutorThread

    context = rclpy.Context()
    rclpy.init(context=context)
    node = Node("idle_side", context=context)
    crashed = []
    monkeypatch.setattr(threading, "excepthook", lambda args: crashed.append(args.exc_value))
    slow = ExecutorThread(node, context=context).start()
    time.sleep(0.1)
    context.try_shutdown()  # as SIGINT does: the context goes first, under the waiting executor
    slow.stop()
    assert not slow._thread.is_alive() and not crashed
    node.destroy_node()


def test_freeze_startup_heap_takes_what_is_alive_out_of_every_collection():
    import gc
    import weakref

    from bresa_msgs_py.executor_thread import freeze_startup_heap

    class Cycle:
        pass

    startup = Cycle()
    startup.me = startup  # a cycle: tracked by the collector
    unreachable = Cycle()
    unreachable.me = unreachable
    garbage = weakref.ref(unreachable)
    del unreachable  # garbage: collected before the freeze, not kept for ever
    try:
        freeze_startup_heap()
        assert garbage() is None
        assert gc.get_freeze_count() > 1000  # the interpreter's, numpy's and pytest's objects too
        assert not any(o is startup for o in gc.get_objects())  # no generation walks it any more
        later = Cycle()
        later.me = later
        assert any(o is later for o in gc.get_objects())  # what comes after is collected as before
    finally:
        gc.unfreeze()  # the rest of the test session as it was
    assert any(o is startup for o in gc.get_objects())
