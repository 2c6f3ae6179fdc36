"""The controller node in this process over real DDS (its own domain): a stale joint state gets zero
torque, malformed joint states and wrenches (the topics are taken serialized) are rejected and counted
and no tick runs on them, a bad action is answered "rejected" while the pose is held, a critic that fails to load keeps
the previous one, a re-hold ends the running action at once and keeps the action sent after it, and a
bad critic at start-up stops the node with a clear error."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from controller_test_helpers import spin_until
from ros_domains import ros_domain

DOMAIN_ID = ros_domain(9)


def test_faults_are_rejected_and_the_pose_held(critic_file, tmp_path):
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ["ROS_DOMAIN_ID"] = DOMAIN_ID
    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState as JointStateMsg
    from std_msgs.msg import Float64MultiArray

    from bresa_controller.controller_node import ControllerNode
    from bresa_core.robot_model import HOME_POSTURE
    from bresa_msgs_py.events import ActionResult, CriticUpdate
    from bresa_msgs_py.qos import critic_qos, event_qos, sensor_qos
    from bresa_msgs_py.robot import JointState
    from bresa_msgs_py.topics import message_type

    # a loaded 2-core machine can take tens of ms from publish to callback: a 0.25 s limit for the test
    rclpy.init(
        args=[
            "--ros-args",
            "-p",
            f"critic_path:={critic_file}",
            "-p",
            "max_state_age:=0.25",
            "-p",
            "eps_safe:=1.0",  # no reflex: an action runs until it ends or is re-held
            "-p",
            "action_time:=0.005",  # at most 5 ticks an action: the test's states are still
            "-p",
            "max_wrench_age:=0.0",  # no wrenches here but a malformed one (the F/T loss: below)
            "-p",
            "max_state_gap:=0.0",
        ]
    )  # the test's states come one by one, seconds apart at times
    try:
        controller = ControllerNode()
        probe = Node("probe")
        got = {"cmd": [], "result": []}
        probe.create_subscription(
            Float64MultiArray,
            "/joint_group_effort_controller/commands",
            lambda m: got["cmd"].append(np.array(m.data)),
            sensor_qos(),
        )
        probe.create_subscription(
            message_type("action_result"),
            "/bresa/action_result",
            lambda m: got["result"].append(ActionResult.from_msg(m)),
            event_qos(),
        )
        pub_js = probe.create_publisher(JointStateMsg, "/joint_states", sensor_qos())
        pub_action = probe.create_publisher(message_type("action"), "/bresa/action", event_qos())
        pub_critic = probe.create_publisher(message_type("critic"), "/bresa/critic", critic_qos())
        executor = SingleThreadedExecutor()
        executor.add_node(controller)
        executor.add_node(probe)

        def state(age_s=0.0, q=HOME_POSTURE):
            now = controller.get_clock().now().nanoseconds - int(age_s * 1e9)
            return JointState(now, np.array(q), np.zeros(7), np.zeros(7)).to_msg()

        # a fresh state: the controller holds the pose it finds (zero task torque at rest on target)
        assert spin_until(executor, hot=controller.hot, predicate=lambda: probe.count_subscribers("/joint_states") > 0)
        pub_js.publish(state())
        assert spin_until(executor, hot=controller.hot, predicate=lambda: len(got["cmd"]) >= 1)
        assert controller.controller is not None and np.abs(got["cmd"][-1]).max() < 1e-6
        # a state older than the limit: zero torque, even off the held pose
        off = HOME_POSTURE + 0.05
        pub_js.publish(state(age_s=1.0, q=off))
        assert spin_until(executor, hot=controller.hot, predicate=lambda: len(got["cmd"]) >= 2)
        np.testing.assert_array_equal(got["cmd"][-1], np.zeros(7))
        # the same state, fresh: the impedance pulls back (non-zero torque)
        pub_js.publish(state(q=off))
        assert spin_until(executor, hot=controller.hot, predicate=lambda: len(got["cmd"]) >= 3)
        assert np.abs(got["cmd"][-1]).max() > 0.1
        # it ramps up at the rate limit (1 Nm per tick); after a stale state's zero, the next command
        # ramps from the zero that went out, not from the torque before it
        for n in range(4, 8):
            pub_js.publish(state(q=off))
            assert spin_until(executor, hot=controller.hot, predicate=lambda: len(got["cmd"]) >= n)
        assert np.abs(got["cmd"][-1]).max() > 3.5
        for n, age in ((8, 1.0), (9, 0.0)):
            pub_js.publish(state(age_s=age, q=off))
            assert spin_until(executor, hot=controller.hot, predicate=lambda: len(got["cmd"]) >= n)
        np.testing.assert_array_equal(got["cmd"][-2], np.zeros(7))
        assert 0.1 < np.abs(got["cmd"][-1]).max() <= 1.0 + 1e-9
        # malformed joint states (the topic is taken serialized): rejected, no tick, no command; the wrench
        # likewise keeps its last reading; the next good state ticks again
        pub_wrench = probe.create_publisher(WrenchStamped, "/ft_sensor/wrench", sensor_qos())
        nan_state = state()
        nan_state.velocity[2] = float("nan")
        wrench_before, ticks_before, commands_before = controller.wrench.copy(), controller.ticks, len(got["cmd"])
        for k, bad in enumerate(
            (b"\x00\x01\x00\x00not a joint state", serialize_message(nan_state), serialize_message(state())[:40])
        ):  # garbage, a NaN velocity, a truncated one
            pub_js.publish(bad)  # one at a time: the sensor QoS keeps the last message only
            assert spin_until(executor, hot=controller.hot, predicate=lambda: controller.rejected["joint_state"] > k)
        assert spin_until(executor, hot=controller.hot, predicate=lambda: pub_wrench.get_subscription_count() > 0)
        pub_wrench.publish(b"\x00\x01\x00\x00\x01")
        assert spin_until(executor, hot=controller.hot, predicate=lambda: controller.rejected["wrench"] == 1)
        assert controller.ticks == ticks_before and len(got["cmd"]) == commands_before
        assert controller.rejected == {"joint_state": 3, "wrench": 1}
        np.testing.assert_array_equal(controller.wrench, wrench_before)
        pub_js.publish(state(q=off))
        assert spin_until(executor, hot=controller.hot, predicate=lambda: len(got["cmd"]) > commands_before)
        # an out-of-range action: "rejected", naming the value; nothing starts
        from bresa_msgs_py.events import ActionCommand

        bad = ActionCommand(7, np.array([0.01, 0.0]), 500.0, 500.0, False).to_msg()
        bad.k1 = 5000.0  # K1 out of range
        pub_action.publish(bad)
        assert spin_until(executor, hot=controller.hot, predicate=lambda: any(r.seq == 7 for r in got["result"]))
        result = [r for r in got["result"] if r.seq == 7][0]
        assert result.reason == "rejected" and "K1 = 5000" in result.error and controller.run is None
        # a critic update that cannot load: the previous critic stays
        before = controller.critic
        said, failed, log = [], [], controller.critics._log  # (what the node logs of it, beside its own log)

        def spy(level, message):
            said.append((level, message))
            try:
                log(level, message)
            except Exception as exc:  # the node's log must take every severity, in any order
                failed.append(exc)

        controller.critics._log = spy
        (tmp_path / "broken.pt").write_bytes(b"not a torchscript file")
        pub_critic.publish(CriticUpdate(str(tmp_path / "broken.pt"), 9).to_msg())
        assert spin_until(executor, hot=controller.hot, predicate=lambda: said and controller.critics.wait_idle(0))
        assert controller.critic is before and controller.critic.version == 1
        ((level, message),) = said  # says why, naming the file
        assert level == "error" and "broken.pt" in message and message.endswith("keeping the previous critic")
        shutil.copy(critic_file, tmp_path / "newer.pt")  # then one that loads: logged at another severity
        pub_critic.publish(CriticUpdate(str(tmp_path / "newer.pt"), 10).to_msg())
        assert spin_until(
            executor, hot=controller.hot, predicate=lambda: len(said) == 2 and controller.critics.wait_idle(0)
        )
        assert said[1][0] == "info" and "loaded from" in said[1][1] and controller.critic is not before and not failed
        # a re-hold ends the running action at once; an action sent right after it waits and then runs
        from std_srvs.srv import Trigger

        pub_action.publish(ActionCommand(20, np.array([0.02, 0.0]), 500.0, 500.0, False).to_msg())
        assert spin_until(executor, hot=controller.hot, predicate=lambda: controller._pending is not None)
        pub_js.publish(state())
        assert spin_until(executor, hot=controller.hot, predicate=lambda: controller.run is not None)  # it runs
        malformed = ActionCommand(20, np.array([0.02, 0.0]), 500.0, 500.0, False).to_msg()
        malformed.k1 = float("nan")
        for stray in (ActionCommand(20, np.array([0.02, 0.0]), 500.0, 500.0, False).to_msg(), malformed):
            pub_action.publish(stray)  # its seq again: no "rejected" answers it, and action 20 goes on
        spin_until(executor, hot=controller.hot, predicate=lambda: False, timeout=0.5)
        assert controller.run is not None and not any(r.seq == 20 for r in got["result"])
        rehold = probe.create_client(Trigger, "/bresa_controller/rehold")
        assert rehold.wait_for_service(timeout_sec=5.0)
        future = rehold.call_async(Trigger.Request())
        assert spin_until(executor, hot=controller.hot, predicate=future.done) and future.result().success
        pub_action.publish(ActionCommand(21, np.array([0.0, 0.0]), 500.0, 500.0, False).to_msg())
        assert spin_until(executor, hot=controller.hot, predicate=lambda: controller._pending is not None)
        ended = [r for r in got["result"] if r.seq == 20]
        assert [(r.reason, r.error) for r in ended] == [("error", "controller re-held (reset)")]
        pub_js.publish(state())  # the next state: the re-hold, then action 21 starts
        assert spin_until(executor, hot=controller.hot, predicate=lambda: controller.seq == 21 and controller.run)
        assert not controller._rehold and not any(r.seq == 21 for r in got["result"])  # running, not dropped

        # the execution in segments when the command asks for them: 5 ticks (the time limit) as 2 + 2 + 1
        def one_tick_until(predicate):
            for _ in range(20):
                pub_js.publish(state())
                if spin_until(executor, hot=controller.hot, predicate=predicate, timeout=0.2):
                    return True
            return False

        assert one_tick_until(lambda: any(r.seq == 21 for r in got["result"]))
        pub_action.publish(ActionCommand(22, np.array([0.01, 0.0]), 500.0, 500.0, False, 2).to_msg())
        assert spin_until(executor, hot=controller.hot, predicate=lambda: controller._pending is not None)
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


@pytest.mark.parametrize("executable", ["controller", "maze"])
def test_the_nodes_help_prints_their_doc_and_starts_nothing(executable):
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=ros_domain(10))
    proc = subprocess.run(
        [str(Path(sys.executable).parent / executable), "--help", "--ros-args", "-p", "dt:=x"],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
    )
    assert proc.returncode == 0, proc.stderr
    first = {"controller": "``ros2 run bresa_controller controller``", "maze": "``ros2 run bresa_sim maze``"}
    assert proc.stdout.startswith(first[executable]) and "--params-file" in proc.stdout


def test_a_bad_critic_at_start_up_is_a_clear_error(tmp_path):
    (tmp_path / "broken.pt").write_bytes(b"nope")
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=ros_domain(11))
    proc = subprocess.run(
        [str(Path(sys.executable).parent / "controller"), "--ros-args", "-p", f"critic_path:={tmp_path / 'broken.pt'}"],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
    )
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
def test_the_shipped_params_files_set_only_parameters_the_controller_declares(name):
    import yaml

    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ["ROS_DOMAIN_ID"] = ros_domain(12)
    import rclpy

    from bresa_controller.controller_node import ControllerNode

    path = Path(__file__).resolve().parents[1] / "config" / name
    given = _flat(yaml.safe_load(path.read_text())["/bresa_controller"]["ros__parameters"])
    rclpy.init(args=["--ros-args", "--params-file", str(path)])  # as shipped, as the README runs them
    try:
        node = ControllerNode()  # an undeclared (misspelt) name in the file would raise here
        for key, value in given.items():
            assert node.get_parameter(key).value == value, key
        assert node.critic is None  # critic_path "": the agent sends the run's critic on /bresa/critic
        if name == "franka.yaml":  # what the robot runs: dry run until told, FIFO ticks
            assert node.dry_run and node.params.thread_priority == 50 and node.params.home_tare
            assert node.wrench_watch.max_ticks == 50  # max_wrench_age 0.05 s of 1 kHz joint states
        node.hot.destroy()
        node.destroy_node()
    finally:
        rclpy.shutdown()


@pytest.mark.parametrize(
    "arg, says",
    [
        ("actoin_time:=1.5", ["unknown parameter of bresa_controller: actoin_time", "action_time"]),
        ("home_clearance_z:=0.05", ["home clearance_z (0.05 m) is below the start's z (0.11 m)"]),
        ("critic_wait:=-1.0", ["critic_wait must be finite and >= 0 s, got -1.0"]),
        ("max_wrench_age:=-0.01", ["max_wrench_age must be finite and >= 0 s, got -0.01"]),
        ("max_state_age:=-1.0", ["max_state_age must be finite and >= 0 s, got -1.0"]),
        ("max_state_gap:=-1.0", ["max_state_gap must be finite and >= 0 s, got -1.0"]),
        ("nullspace_stiffness:=-1.0", ["nullspace_stiffness must be finite and >= 0 Nm/rad, got -1.0"]),
        ("eps_safe:=1.5", ["eps_safe must be in [0, 1], got 1.5"]),
        ("force_limit:=0.0", ["force_limit must be finite and > 0 N, got 0.0"]),
        ("action_time:=0.0", ["action_time must be finite and > 0 s, got 0.0"]),
        ("action_time:=0.0005", ["action_time must be at least one tick (0.001 s), got 0.0005"]),
        ("joint_names:=[a,b]", ["joint_names must be 7 different names, got ['a', 'b']"]),
        ("tare_samples:=0", ["tare_samples must be >= 1, got 0"]),
        ("tip_z:=.nan", ["tip_z must be a finite number, got nan"]),
        ("speed:=.inf", ["speed must be finite and > 0 m/s, got inf"]),
        ("goal:=[0.5,0.1]", ["goal must be [x, y, radius >= 0]"]),
        ("goal:=[0.5,0.1,.nan]", ["goal must be [x, y, radius >= 0], finite"]),
        (
            "stats_path:=/no/such/dir/stats.json",
            ["stats_path /no/such/dir/stats.json: /no/such/dir is not a directory"],
        ),
    ],
)
def test_a_misspelt_or_bad_parameter_stops_the_controller_with_a_clear_error(critic_file, arg, says):
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=ros_domain(13))
    proc = subprocess.run(
        [str(Path(sys.executable).parent / "controller"), "--ros-args", "-p", f"critic_path:={critic_file}", "-p", arg],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
    )
    assert proc.returncode == 2, proc.stdout + proc.stderr
    out = proc.stdout + proc.stderr
    assert all(text in out for text in says), out
    assert "Traceback" not in out
