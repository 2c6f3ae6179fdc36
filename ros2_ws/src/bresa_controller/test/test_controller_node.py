"""The controller node in this process over real DDS (its own domain): a stale joint state gets zero
torque, malformed joint states and wrenches (the topics are taken serialized) are rejected and counted
and no tick runs on them, a bad action is answered "rejected" while the pose is held, a critic that fails to load keeps
the previous one, a re-hold ends the running action at once and keeps the action sent after it, and a
bad critic at start-up stops the node with a clear error."""
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

DOMAIN_ID = "55"


@pytest.fixture(scope="module")
def critic_file(tmp_path_factory):
    from bresa_agent.config import load_run_config
    from bresa_agent.critic_export import export_critic
    from bresa_agent.tasks import make_env
    from bresa_agent.trainer import build_agent

    run = load_run_config("maze", "bresa", overrides=["agent.hidden=[16,16]"])
    env = make_env(run)
    agent = build_agent(run, env, np.random.default_rng(0))
    return export_critic(agent, tmp_path_factory.mktemp("critic") / "critic.pt", 1)


def _spin_until(executor, predicate, timeout=10.0, hot=None):
    """Spin the executor (and the controller's hot loop, as its main() does) until ``predicate()``."""
    deadline = time.monotonic() + timeout
    while not predicate() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.005)
        if hot is not None:
            hot.spin_once(0.005)
    return predicate()


def _probe():
    """The test's side of the controller's topics (after ``rclpy.init``): a node that records the action
    results and the torque commands and publishes joint states, wrenches and actions."""
    from types import SimpleNamespace

    from geometry_msgs.msg import WrenchStamped
    from rclpy.node import Node
    from sensor_msgs.msg import JointState as JointStateMsg
    from std_msgs.msg import Float64MultiArray

    from bresa_msgs_py.events import ActionResult
    from bresa_msgs_py.qos import event_qos, sensor_qos

    node = Node("probe")
    probe = SimpleNamespace(node=node, results=[], commands=[])
    node.create_subscription(Float64MultiArray, "/bresa/action_result",
                             lambda m: probe.results.append(ActionResult.from_msg(m)), event_qos())
    node.create_subscription(Float64MultiArray, "/joint_group_effort_controller/commands",
                             lambda m: probe.commands.append(np.array(m.data)), sensor_qos())
    probe.js = node.create_publisher(JointStateMsg, "/joint_states", sensor_qos())
    probe.wrench = node.create_publisher(WrenchStamped, "/ft_sensor/wrench", sensor_qos())
    probe.action = node.create_publisher(Float64MultiArray, "/bresa/action", event_qos())
    return probe


def test_faults_are_rejected_and_the_pose_held(critic_file, tmp_path):
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ["ROS_DOMAIN_ID"] = DOMAIN_ID
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from geometry_msgs.msg import WrenchStamped
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState as JointStateMsg
    from std_msgs.msg import Float64MultiArray, String

    from bresa_controller.controller_node import ControllerNode
    from bresa_controller.robot_model import HOME_POSTURE
    from bresa_msgs_py.events import ActionResult, CriticUpdate
    from bresa_msgs_py.qos import critic_qos, event_qos, sensor_qos
    from bresa_msgs_py.robot import JointState

    # a loaded 2-core machine can take tens of ms from publish to callback: a 0.25 s limit for the test
    rclpy.init(args=["--ros-args", "-p", f"critic_path:={critic_file}", "-p", "max_state_age:=0.25",
                     "-p", "eps_safe:=1.0",  # no reflex: an action runs until it ends or is re-held
                     "-p", "action_time:=0.005",  # at most 5 ticks an action: the test's states are still
                     "-p", "max_wrench_age:=0.0"])  # no wrenches here but a malformed one (the F/T loss: below)
    try:
        controller = ControllerNode()
        probe = Node("probe")
        got = {"cmd": [], "result": []}
        probe.create_subscription(Float64MultiArray, "/joint_group_effort_controller/commands",
                                  lambda m: got["cmd"].append(np.array(m.data)), sensor_qos())
        probe.create_subscription(Float64MultiArray, "/bresa/action_result",
                                  lambda m: got["result"].append(ActionResult.from_msg(m)), event_qos())
        pub_js = probe.create_publisher(JointStateMsg, "/joint_states", sensor_qos())
        pub_action = probe.create_publisher(Float64MultiArray, "/bresa/action", event_qos())
        pub_critic = probe.create_publisher(String, "/bresa/critic", critic_qos())
        executor = SingleThreadedExecutor()
        executor.add_node(controller)
        executor.add_node(probe)

        def state(age_s=0.0, q=HOME_POSTURE):
            now = controller.get_clock().now().nanoseconds - int(age_s * 1e9)
            return JointState(now, np.array(q), np.zeros(7), np.zeros(7)).to_msg()

        # a fresh state: the controller holds the pose it finds (zero task torque at rest on target)
        assert _spin_until(executor, hot=controller.hot, predicate=lambda: probe.count_subscribers("/joint_states") > 0)
        pub_js.publish(state())
        assert _spin_until(executor, hot=controller.hot, predicate=lambda: len(got["cmd"]) >= 1)
        assert controller.controller is not None and np.abs(got["cmd"][-1]).max() < 1e-6
        # a state older than the limit: zero torque, even off the held pose
        off = HOME_POSTURE + 0.05
        pub_js.publish(state(age_s=1.0, q=off))
        assert _spin_until(executor, hot=controller.hot, predicate=lambda: len(got["cmd"]) >= 2)
        np.testing.assert_array_equal(got["cmd"][-1], np.zeros(7))
        # the same state, fresh: the impedance pulls back (non-zero torque)
        pub_js.publish(state(q=off))
        assert _spin_until(executor, hot=controller.hot, predicate=lambda: len(got["cmd"]) >= 3)
        assert np.abs(got["cmd"][-1]).max() > 0.1
        # malformed joint states (the topic is taken serialized): rejected, no tick, no command; the wrench
        # likewise keeps its last reading; the next good state ticks again
        pub_wrench = probe.create_publisher(WrenchStamped, "/ft_sensor/wrench", sensor_qos())
        nan_state = state()
        nan_state.velocity[2] = float("nan")
        wrench_before, ticks_before, commands_before = controller.wrench.copy(), controller.ticks, len(got["cmd"])
        for k, bad in enumerate((b"\x00\x01\x00\x00not a joint state", serialize_message(nan_state),
                                 serialize_message(state())[:40])):  # garbage, a NaN velocity, a truncated one
            pub_js.publish(bad)  # one at a time: the sensor QoS keeps the last message only
            assert _spin_until(executor, hot=controller.hot, predicate=lambda: controller.rejected["joint_state"] > k)
        assert _spin_until(executor, hot=controller.hot, predicate=lambda: pub_wrench.get_subscription_count() > 0)
        pub_wrench.publish(b"\x00\x01\x00\x00\x01")
        assert _spin_until(executor, hot=controller.hot, predicate=lambda: controller.rejected["wrench"] == 1)
        assert controller.ticks == ticks_before and len(got["cmd"]) == commands_before
        assert controller.rejected == {"joint_state": 3, "wrench": 1}
        np.testing.assert_array_equal(controller.wrench, wrench_before)
        pub_js.publish(state(q=off))
        assert _spin_until(executor, hot=controller.hot, predicate=lambda: len(got["cmd"]) > commands_before)
        # an out-of-range action: "rejected", naming the value; nothing starts
        from bresa_msgs_py.events import ActionCommand

        bad = ActionCommand(7, np.array([0.01, 0.0]), 500.0, 500.0, False).to_msg()
        bad.data[3] = 5000.0  # K1 out of range
        pub_action.publish(bad)
        assert _spin_until(executor, hot=controller.hot, predicate=lambda: any(r.seq == 7 for r in got["result"]))
        result = [r for r in got["result"] if r.seq == 7][0]
        assert result.reason == "rejected" and "K1 = 5000" in result.error and controller.run is None
        # a critic update that cannot load: the previous critic stays
        before = controller.critic
        (tmp_path / "broken.pt").write_bytes(b"not a torchscript file")
        pub_critic.publish(CriticUpdate(str(tmp_path / "broken.pt"), 9).to_msg())
        _spin_until(executor, hot=controller.hot, predicate=lambda: False, timeout=2.0)
        assert controller.critic is before and controller.critic.version == 1
        # a re-hold ends the running action at once; an action sent right after it waits and then runs
        from std_srvs.srv import Trigger

        pub_action.publish(ActionCommand(20, np.array([0.02, 0.0]), 500.0, 500.0, False).to_msg())
        assert _spin_until(executor, hot=controller.hot, predicate=lambda: controller._pending is not None)
        pub_js.publish(state())
        assert _spin_until(executor, hot=controller.hot, predicate=lambda: controller.run is not None)  # it runs
        rehold = probe.create_client(Trigger, "/bresa_controller/rehold")
        assert rehold.wait_for_service(timeout_sec=5.0)
        future = rehold.call_async(Trigger.Request())
        assert _spin_until(executor, hot=controller.hot, predicate=future.done) and future.result().success
        pub_action.publish(ActionCommand(21, np.array([0.0, 0.0]), 500.0, 500.0, False).to_msg())
        assert _spin_until(executor, hot=controller.hot, predicate=lambda: controller._pending is not None)
        ended = [r for r in got["result"] if r.seq == 20]
        assert [(r.reason, r.error) for r in ended] == [("error", "controller re-held (reset)")]
        pub_js.publish(state())  # the next state: the re-hold, then action 21 starts
        assert _spin_until(executor, hot=controller.hot, predicate=lambda: controller.seq == 21 and controller.run)
        assert not controller._rehold and not any(r.seq == 21 for r in got["result"])  # running, not dropped
        # the execution in segments when the command asks for them: 5 ticks (the time limit) as 2 + 2 + 1
        def one_tick_until(predicate):
            for _ in range(20):
                pub_js.publish(state())
                if _spin_until(executor, hot=controller.hot, predicate=predicate, timeout=0.2):
                    return True
            return False

        assert one_tick_until(lambda: any(r.seq == 21 for r in got["result"]))
        pub_action.publish(ActionCommand(22, np.array([0.01, 0.0]), 500.0, 500.0, False, 2).to_msg())
        assert _spin_until(executor, hot=controller.hot, predicate=lambda: controller._pending is not None)
        assert one_tick_until(lambda: any(r.seq == 22 for r in got["result"]))
        result = [r for r in got["result"] if r.seq == 22][0]
        assert (result.reason, result.minor_steps) == ("timeout", 5) and result.segments.shape == (3, 35)
        from bresa_msgs_py.events import segment_fields

        segs = [segment_fields(row) for row in result.segments]
        assert [s["continued"][0] for s in segs] == [1.0, 1.0, 0.0]
        np.testing.assert_array_equal(segs[0]["next_minor_action"], segs[1]["minor_action"])
        np.testing.assert_array_equal(segs[0]["minor_action"][2:], [500.0, 500.0])
        assert [r.segments.shape[0] for r in got["result"] if r.seq == 21] == [0]  # none asked for: none sent
        executor.shutdown()
        probe.destroy_node()
        controller.destroy_node()
    finally:
        rclpy.shutdown()


def test_an_action_before_the_first_critic_waits_for_it_or_is_rejected_after_critic_wait(critic_file):
    """Bresa without a critic yet: an action waits ``critic_wait`` (0.3 s here) for the first one, then is
    rejected saying so; an action whose critic comes while it waits runs (the critic and the actions come on
    different threads, in no fixed order: a loaded machine once delivered the agent's first critic after its
    first action)."""
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ["ROS_DOMAIN_ID"] = "74"
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from std_msgs.msg import String

    from bresa_controller.controller_node import ControllerNode
    from bresa_controller.robot_model import HOME_POSTURE
    from bresa_msgs_py.events import ActionCommand, CriticUpdate
    from bresa_msgs_py.qos import critic_qos
    from bresa_msgs_py.robot import JointState, Wrench

    rclpy.init(args=["--ros-args", "-p", "max_state_age:=0.0", "-p", "eps_safe:=1.0", "-p", "critic_wait:=0.3",
                     "-p", "action_time:=10.0"])
    try:
        controller = ControllerNode()
        p = _probe()
        pub_critic = p.node.create_publisher(String, "/bresa/critic", critic_qos())
        executor = SingleThreadedExecutor()
        executor.add_node(controller)
        executor.add_node(p.node)
        q = np.array(HOME_POSTURE)

        def tick(until, timeout=10.0):
            deadline = time.monotonic() + timeout
            while not until() and time.monotonic() < deadline:
                p.wrench.publish(Wrench(0, "world", np.zeros(3), np.zeros(3)).to_msg())
                controller.hot.spin_once(0.002)
                p.js.publish(JointState(0, q, np.zeros(7), np.zeros(7)).to_msg())
                controller.hot.spin_once(0.002)
                executor.spin_once(timeout_sec=0.0)
            return until()

        def result(seq):
            return next((r for r in p.results if r.seq == seq), None)

        assert tick(lambda: controller.controller is not None and p.action.get_subscription_count() > 0)
        sent = time.monotonic()
        p.action.publish(ActionCommand(1, np.array([0.02, 0.0]), 500.0, 500.0, False).to_msg())
        assert tick(lambda: result(1) is not None)
        assert time.monotonic() - sent >= 0.3 and controller.run is None
        assert result(1).reason == "rejected" and "no critic loaded within 0.3 s (publish /bresa/critic)" in result(1).error
        # the next action waits; its critic comes meanwhile: it runs, under the reflex
        p.action.publish(ActionCommand(2, np.array([0.02, 0.0]), 500.0, 500.0, False).to_msg())
        assert tick(lambda: controller._pending is not None and controller._pending.seq == 2)
        assert tick(lambda: False, timeout=0.1) is False and controller.run is None  # waiting, not started
        pub_critic.publish(CriticUpdate(str(critic_file), 1).to_msg())
        assert tick(lambda: controller.run is not None and controller.seq == 2)
        assert result(2) is None and controller.critic.version == 1
        executor.shutdown()
        p.node.destroy_node()
        controller.destroy_node()
    finally:
        rclpy.shutdown()


def test_a_lost_ft_sensor_ends_the_action_holds_and_rejects_actions_until_it_is_back(critic_file):
    """No wrench for ``max_wrench_age`` (20 ms here) of joint states: a running action ends with an error
    naming the F/T topic, the pose is held (the impedance torque toward it, not zero), and actions are rejected
    until wrenches arrive again; before the first wrench too."""
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ["ROS_DOMAIN_ID"] = "70"
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from bresa_controller.controller_node import ControllerNode
    from bresa_controller.robot_model import HOME_POSTURE
    from bresa_msgs_py.events import ActionCommand
    from bresa_msgs_py.robot import JointState, Wrench

    rclpy.init(args=["--ros-args", "-p", f"critic_path:={critic_file}", "-p", "max_state_age:=0.0",
                     "-p", "eps_safe:=1.0", "-p", "max_wrench_age:=0.02", "-p", "action_time:=10.0"])
    try:
        controller = ControllerNode()
        p = _probe()
        probe, results, commands = p.node, p.results, p.commands
        pub_js, pub_wrench, pub_action = p.js, p.wrench, p.action
        executor = SingleThreadedExecutor()
        executor.add_node(controller)
        executor.add_node(probe)
        q = np.array(HOME_POSTURE)

        def tick(wrench: bool, until, timeout=10.0):
            """Joint states (and wrenches) to the controller's ticks until ``until()``."""
            deadline = time.monotonic() + timeout
            while not until() and time.monotonic() < deadline:
                if wrench:
                    pub_wrench.publish(Wrench(0, "world", np.zeros(3), np.zeros(3)).to_msg())
                    controller.hot.spin_once(0.002)
                pub_js.publish(JointState(0, q, np.zeros(7), np.zeros(7)).to_msg())
                controller.hot.spin_once(0.002)
                executor.spin_once(timeout_sec=0.0)
            return until()

        def result(seq):
            return next((r for r in results if r.seq == seq), None)

        assert tick(False, lambda: controller.controller is not None and pub_action.get_subscription_count() > 0)
        pub_action.publish(ActionCommand(1, np.array([0.02, 0.0]), 500.0, 500.0, False).to_msg())
        assert tick(False, lambda: result(1) is not None)
        assert result(1).reason == "rejected" and "no F/T wrench yet" in result(1).error
        assert "/ft_sensor/wrench" in result(1).error
        # wrenches: the action runs (the test's states stand still, so it runs until they stop)
        assert tick(True, lambda: controller.wrench_watch.gap <= 1)
        pub_action.publish(ActionCommand(2, np.array([0.02, 0.0]), 500.0, 500.0, False).to_msg())
        assert tick(True, lambda: controller.run is not None and controller.seq == 2)
        assert tick(True, lambda: controller.run.steps > 10)
        # the wrenches stop: after 20 joint states the action ends with the reason, and the pose holds
        ticks = controller.ticks
        assert tick(False, lambda: result(2) is not None)
        assert result(2).reason == "error" and "no F/T wrench for 21 ms of joint states" in result(2).error
        assert 20 <= controller.ticks - ticks <= 22 and controller.run is None
        q = np.array(HOME_POSTURE) + 0.05  # pushed off the held pose: the impedance pulls back (not zero torque)
        n = len(commands)
        assert tick(False, lambda: len(commands) > n + 5)
        assert np.abs(commands[-1]).max() > 0.1
        pub_action.publish(ActionCommand(3, np.array([0.02, 0.0]), 500.0, 500.0, False).to_msg())
        assert tick(False, lambda: result(3) is not None) and result(3).reason == "rejected"
        # the sensor is back: actions run again
        assert tick(True, lambda: controller.wrench_watch.gap <= 1)
        pub_action.publish(ActionCommand(4, np.array([0.0, 0.0]), 500.0, 500.0, False).to_msg())
        assert tick(True, lambda: controller.seq == 4)
        executor.shutdown()
        probe.destroy_node()
        controller.destroy_node()
    finally:
        rclpy.shutdown()


def test_the_ft_tare_subtracts_the_still_reading_and_refuses_a_moving_one(critic_file):
    """``/bresa_controller/tare`` with the callbacks on their own thread (as in ``main``): the mean of 20
    still readings with an offset becomes the bias, and the state reads the wrench less it; readings that
    vary by 3 N are refused and the bias stays; with ``home_tare`` a homing ends with a tare."""
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ["ROS_DOMAIN_ID"] = "71"
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from std_srvs.srv import Trigger

    from bresa_controller.controller_node import HOME_SERVICE, TARE_SERVICE, ControllerNode
    from bresa_controller.homing import HomingConfig
    from bresa_controller.robot_model import HOME_POSTURE
    from bresa_msgs_py.executor_thread import ExecutorThread
    from bresa_msgs_py.robot import JointState, Wrench

    rclpy.init(args=["--ros-args", "-p", f"critic_path:={critic_file}", "-p", "max_state_age:=0.0",
                     "-p", "tare_samples:=20", "-p", "home_tare:=true"])
    slow = None
    try:
        controller = ControllerNode()
        slow = ExecutorThread(controller).start()
        p = _probe()
        probe, pub_js, pub_wrench = p.node, p.js, p.wrench
        tare, home = probe.create_client(Trigger, TARE_SERVICE), probe.create_client(Trigger, HOME_SERVICE)
        executor = SingleThreadedExecutor()
        executor.add_node(probe)
        offset = np.array([1.5, -2.0, 4.0, 0.02, 0.0, -0.01])
        k = [0]

        def tick_until(predicate, noise=0.0, timeout=20.0):
            deadline = time.monotonic() + timeout
            while not predicate() and time.monotonic() < deadline:
                k[0] += 1
                w = offset + noise * (-1) ** k[0] * np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
                pub_wrench.publish(Wrench(0, "world", w[:3], w[3:]).to_msg())
                controller.hot.spin_once(0.002)
                pub_js.publish(JointState(0, np.array(HOME_POSTURE), np.zeros(7), np.zeros(7)).to_msg())
                controller.hot.spin_once(0.002)
                executor.spin_once(timeout_sec=0.0)
            return predicate()

        assert tick_until(lambda: controller.controller is not None and tare.service_is_ready()
                          and controller.wrench_watch.gap <= 1)
        np.testing.assert_allclose(controller.controller.state[6:9], offset[:3])  # untared: the offset
        call = tare.call_async(Trigger.Request())
        assert tick_until(call.done)
        assert call.result().success and "F/T bias force [1.50, -2.00, 4.00] N" in call.result().message
        np.testing.assert_allclose(controller.wrench_bias, offset)
        assert tick_until(lambda: False, timeout=0.2) is False
        np.testing.assert_allclose(controller.controller.state[6:12], np.zeros(6), atol=1e-12)
        # a force that varies by +-3 N: refused, the bias stays
        call = tare.call_async(Trigger.Request())
        assert tick_until(call.done, noise=3.0)
        assert not call.result().success and "varied by up to 3.00 N" in call.result().message
        np.testing.assert_allclose(controller.wrench_bias, offset)
        # a homing that is already at the start (here the still arm's tip), then its tare
        offset = offset + np.array([0.5, 0.0, 0.0, 0.0, 0.0, 0.0])
        controller.homing_config = HomingConfig(start=tuple(controller.controller.position), clearance_z=1.0)
        call = home.call_async(Trigger.Request())
        assert tick_until(call.done)
        message = call.result().message
        assert call.result().success and message.startswith("at the start") and "F/T bias force [2.00," in message
        executor.shutdown()
        probe.destroy_node()
    finally:
        if slow is not None:
            slow.stop()
        rclpy.shutdown()


def test_a_bad_critic_at_start_up_is_a_clear_error(tmp_path):
    (tmp_path / "broken.pt").write_bytes(b"nope")
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID="56")
    proc = subprocess.run([str(Path(sys.executable).parent / "controller"), "--ros-args", "-p",
                           f"critic_path:={tmp_path / 'broken.pt'}"], capture_output=True, text=True, timeout=120,
                          env=env)
    assert proc.returncode == 2
    assert "cannot load the critic" in proc.stdout + proc.stderr


def _flat(params, prefix=""):
    """A params file's ``ros__parameters`` as ROS names (``topics.wrench``) and values."""
    out = {}
    for key, value in params.items():
        if isinstance(value, dict):
            out.update(_flat(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


@pytest.mark.parametrize("name", ["controller.yaml", "franka.yaml"])
def test_the_shipped_params_files_set_only_parameters_the_controller_declares(critic_file, name):
    import yaml

    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ["ROS_DOMAIN_ID"] = "67"
    import rclpy

    from bresa_controller.controller_node import ControllerNode

    path = Path(__file__).resolve().parents[1] / "config" / name
    given = _flat(yaml.safe_load(path.read_text())["/bresa_controller"]["ros__parameters"])
    rclpy.init(args=["--ros-args", "--params-file", str(path), "-p", f"critic_path:={critic_file}"])
    try:
        node = ControllerNode()  # an undeclared (misspelt) name in the file would raise here
        for key, value in given.items():
            if key != "critic_path":
                assert node.get_parameter(key).value == value, key
        if name == "franka.yaml":  # what the robot runs: dry run until told, FIFO ticks
            assert node.dry_run and node.params.thread_priority == 50 and node.params.home_tare
            assert node.wrench_watch.max_ticks == 50  # max_wrench_age 0.05 s of 1 kHz joint states
        node.hot.destroy()
        node.destroy_node()
    finally:
        rclpy.shutdown()


@pytest.mark.parametrize("arg, says", [
    ("actoin_time:=1.5", ["unknown parameter of bresa_controller: actoin_time", "action_time"]),
    ("home_clearance_z:=0.05", ["home clearance_z (0.05 m) is below the start's z (0.11 m)"]),
])
def test_a_misspelt_or_bad_parameter_stops_the_controller_with_a_clear_error(critic_file, arg, says):
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID="68")
    proc = subprocess.run([str(Path(sys.executable).parent / "controller"), "--ros-args", "-p",
                           f"critic_path:={critic_file}", "-p", arg],
                          capture_output=True, text=True, timeout=120, env=env)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    out = proc.stdout + proc.stderr
    assert all(text in out for text in says), out
    assert "Traceback" not in out


def test_while_homing_actions_are_refused_and_the_time_limit_answers(critic_file):
    """``/bresa_controller/home`` with the node's callbacks on their own thread, as in ``main``: the joint
    states here never move, so the homing runs until ``home_timeout`` (0.3 s of ticks) and answers
    success false, holding; meanwhile an action is rejected, and a second call waits for the first.
    Without joint states the call gives up by itself."""
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ["ROS_DOMAIN_ID"] = "69"
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from std_srvs.srv import Trigger

    from bresa_controller.controller_node import HOME_SERVICE, ControllerNode
    from bresa_controller.robot_model import HOME_POSTURE
    from bresa_msgs_py.events import ActionCommand
    from bresa_msgs_py.executor_thread import ExecutorThread
    from bresa_msgs_py.robot import JointState

    rclpy.init(args=["--ros-args", "-p", f"critic_path:={critic_file}", "-p", "max_state_age:=0.0",
                     "-p", "home_timeout:=0.3", "-p", "home_start:=[0.45, 0.0, 0.11]", "-p", "max_wrench_age:=0.0"])
    slow = None
    try:
        controller = ControllerNode()
        slow = ExecutorThread(controller).start()  # the services, as main() runs them
        p = _probe()
        probe, results, pub_js, pub_action = p.node, p.results, p.js, p.action
        home = probe.create_client(Trigger, HOME_SERVICE)
        executor = SingleThreadedExecutor()
        executor.add_node(probe)

        def tick_until(predicate, timeout=20.0):
            """Joint states (the home posture, at rest) to the controller's ticks until ``predicate()``."""
            deadline = time.monotonic() + timeout
            while not predicate() and time.monotonic() < deadline:
                pub_js.publish(JointState(0, np.array(HOME_POSTURE), np.zeros(7), np.zeros(7)).to_msg())
                controller.hot.spin_once(0.002)
                executor.spin_once(timeout_sec=0.0)
            return predicate()

        # before any joint state: nothing ticks the homing, so the call gives up after home_timeout + 5 s
        assert home.wait_for_service(timeout_sec=10.0)
        alone = home.call_async(Trigger.Request())
        executor.spin_until_future_complete(alone, timeout_sec=10.0)
        assert alone.done() and not alone.result().success and "no joint states" in alone.result().message
        assert controller._request is None and controller._rehold  # the first state holds where it is
        assert tick_until(lambda: controller.controller is not None and not controller._rehold)
        first = home.call_async(Trigger.Request())
        assert tick_until(lambda: controller._request is not None and controller._request.homing is not None)
        ticks = controller.ticks
        second = home.call_async(Trigger.Request())
        pub_action.publish(ActionCommand(3, np.array([0.01, 0.0]), 500.0, 500.0, False).to_msg())
        assert tick_until(lambda: any(r.seq == 3 for r in results) or first.done())
        (result,) = [r for r in results if r.seq == 3]
        assert result.reason == "rejected" and result.error == "the controller is homing"
        assert tick_until(first.done)
        answer = first.result()
        assert not answer.success and "not at the start after 0.3 s" in answer.message, answer.message
        assert controller.ticks - ticks >= 300 and not second.done()
        assert tick_until(second.done)  # then the second homing, from where the first held
        assert not second.result().success and "not at the start after 0.3 s" in second.result().message
        assert controller.ticks - ticks >= 600 and controller._request is None
        # the controller holds again: the next action runs
        pub_action.publish(ActionCommand(4, np.array([0.0, 0.0]), 500.0, 500.0, False).to_msg())
        assert tick_until(lambda: controller.seq == 4)
        executor.shutdown()
        probe.destroy_node()
    finally:
        if slow is not None:
            slow.stop()
        rclpy.shutdown()
