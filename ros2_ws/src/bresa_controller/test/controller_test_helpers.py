"""Helpers for the controller node's in-process tests (``conftest`` is not importable by name: every
package's tests have one)."""

import os
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from bresa_core.critic_file import RiskModule, write_critic

OBS_CENTER = np.array([0.5, 0.0, 0.14, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
OBS_SCALE = np.array([0.175, 0.175, 0.06, 0.5, 0.5, 0.5, 60.0, 60.0, 60.0, 5.0, 5.0, 5.0])
ACT_CENTER = np.array([0.0, 0.0, 650.0, 650.0])
ACT_SCALE = np.array([0.03, 0.03, 350.0, 350.0])
"""A normalization of the maze's ranges (position, velocity, force and torque; dx, dy, K1, K2), as the
agent's export of a maze critic holds one."""


def critic_module(hidden=(16, 16), seed=0, gain=1.0, cls=RiskModule) -> RiskModule:
    """Q_risk of random twin networks (nn.Linear's initialization, times ``gain``) on the maze's (s, a): the
    module of a critic file, as the agent exports one before any training."""
    rng = np.random.default_rng(seed)
    sizes = [len(OBS_CENTER) + len(ACT_CENTER), *hidden, 1]
    layers = []
    for fan_in, fan_out in zip(sizes[:-1], sizes[1:]):
        bound = gain / np.sqrt(fan_in)
        layers.append((rng.uniform(-bound, bound, (2, fan_in, fan_out)), rng.uniform(-bound, bound, (2, 1, fan_out))))
    return cls(layers, OBS_CENTER, OBS_SCALE, ACT_CENTER, ACT_SCALE)


def write_test_critic(path: Path, version: int = 1, **module) -> Path:
    """A critic file of ``critic_module(**module)`` at ``path`` (bresa_core's writer, as the agent's export)."""
    return write_critic(path, critic_module(**module), version)


def spin_until(executor, predicate, timeout=10.0, hot=None):
    """Spin the executor (and the controller's hot loop, as its main() does) until ``predicate()``."""
    deadline = time.monotonic() + timeout
    while not predicate() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.005)
        if hot is not None:
            hot.spin_once(0.005)
    return predicate()


def probe_node():
    """The test's side of the controller's topics (after ``rclpy.init``): a node that records the action
    results and the torque commands and publishes joint states, wrenches and actions."""
    from types import SimpleNamespace

    from geometry_msgs.msg import WrenchStamped
    from rclpy.node import Node
    from sensor_msgs.msg import JointState as JointStateMsg
    from std_msgs.msg import Float64MultiArray

    from bresa_msgs_py.events import ActionResult
    from bresa_msgs_py.qos import event_qos, sensor_qos
    from bresa_msgs_py.topics import message_type

    node = Node("probe")
    probe = SimpleNamespace(node=node, results=[], commands=[])
    node.create_subscription(
        message_type("action_result"),
        "/bresa/action_result",
        lambda m: probe.results.append(ActionResult.from_msg(m)),
        event_qos(),
    )
    node.create_subscription(
        Float64MultiArray,
        "/joint_group_effort_controller/commands",
        lambda m: probe.commands.append(np.array(m.data)),
        sensor_qos(),
    )
    probe.js = node.create_publisher(JointStateMsg, "/joint_states", sensor_qos())
    probe.wrench = node.create_publisher(WrenchStamped, "/ft_sensor/wrench", sensor_qos())
    probe.action = node.create_publisher(message_type("action"), "/bresa/action", event_qos())
    return probe


class Ticker:
    """The sim's side of the controller's ticks: a wrench (``wrench``: a 6-vector, a function giving one,
    or None for none) then a joint state at ``q``, at rest, the controller's hot loop spun after each (as
    its main() spins it), then the test's executor once; ``until(predicate)`` repeats that."""

    def __init__(self, controller, executor, probe, q=None, wrench=np.zeros(6), timeout=10.0):
        from bresa_core.robot_model import HOME_POSTURE
        from bresa_msgs_py.robot import PANDA_JOINTS as JOINTS

        self.controller, self.executor, self.probe = controller, executor, probe
        self.q = np.array(HOME_POSTURE if q is None else q)
        self.wrench, self.timeout = wrench, timeout
        self.stamp = 0
        """The states' stamp (ns), or a function giving it."""
        self.frame = "world"
        """The wrenches' frame_id."""
        self.names = JOINTS

    def until(self, predicate, timeout=None) -> bool:
        from bresa_msgs_py.robot import JointState, Wrench

        deadline = time.monotonic() + (self.timeout if timeout is None else timeout)
        while not predicate() and time.monotonic() < deadline:
            w = self.wrench() if callable(self.wrench) else self.wrench
            if w is not None:
                self.probe.wrench.publish(Wrench(0, self.frame, w[:3], w[3:]).to_msg())
                self.controller.hot.spin_once(0.002)
            stamp = self.stamp() if callable(self.stamp) else self.stamp
            self.probe.js.publish(JointState(stamp, self.q, np.zeros(7), np.zeros(7), self.names).to_msg())
            self.controller.hot.spin_once(0.002)
            self.executor.spin_once(timeout_sec=0.0)
        return predicate()


@contextmanager
def controller_in_process(domain: str, *params: str, callbacks_thread: bool = False):
    """A ControllerNode in this process on DDS domain ``domain`` (loopback only) with ``-p`` ``params``
    (``key:=value``), the test's probe (``probe_node``) and an executor: yields (controller, probe,
    executor). ``callbacks_thread``: the node's callbacks (services, critic) on their own thread, as its
    main() runs them, and the executor spins the probe alone; the test spins the hot loop either way."""
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ["ROS_DOMAIN_ID"] = domain
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from bresa_controller.controller_node import ControllerNode
    from bresa_msgs_py.executor_thread import ExecutorThread

    rclpy.init(args=["--ros-args", *[arg for p in params for arg in ("-p", p)]])
    callbacks = None
    try:
        controller = ControllerNode()
        if callbacks_thread:
            callbacks = ExecutorThread(controller).start()
        probe = probe_node()
        executor = SingleThreadedExecutor()
        if not callbacks_thread:
            executor.add_node(controller)
        executor.add_node(probe.node)
        try:
            yield controller, probe, executor
        finally:  # a failed assertion too: the next test's rclpy starts clean
            executor.shutdown()
            probe.node.destroy_node()
            if not callbacks_thread:
                controller.destroy_node()
    finally:
        if callbacks is not None:
            callbacks.stop()
        rclpy.shutdown()
