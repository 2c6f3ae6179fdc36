"""The sim node's ``franka_ros2`` profile, as the installed executable in a process of its own, heard over real
DDS on a domain of this module's: franka_ros2's topics, rates, QoS, frame ids and joint names, and an effort
input that holds the last command for ever (JointGroupEffortController), where the ``bresa`` profile zeroes it."""

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from ros_domains import ros_domain

DOMAIN_ID = ros_domain(8)
BIN = Path(sys.executable).parent
TAU = np.array([0.5, -0.25, 0.0, 0.1, 0.0, 0.0, 0.0])


def _env() -> dict:
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=DOMAIN_ID)
    env.pop("ROS_STATIC_PEERS", None)
    return env


class Probe:
    """A node in this process that hears the profile's topics (each as its real reader would subscribe) and
    publishes effort commands."""

    def __init__(self):
        os.environ.update(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=DOMAIN_ID)
        import rclpy
        from geometry_msgs.msg import WrenchStamped
        from rclpy.executors import SingleThreadedExecutor
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray

        from bresa_msgs_py.qos import sensor_qos, stream_qos

        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node("probe", context=self.context)
        self.lock = threading.Lock()
        self.got: dict[str, list] = {k: [] for k in ("franka", "merged", "base", "stiffness", "reliable_wrench")}
        base = "/franka_robot_state_broadcaster/external_wrench_in_"
        for key, msg_type, topic, qos in (
            ("franka", JointState, "/franka/joint_states", sensor_qos()),
            ("merged", JointState, "/joint_states", stream_qos(True, 10)),
            ("base", WrenchStamped, base + "base_frame", stream_qos(False, 1)),
            ("stiffness", WrenchStamped, base + "stiffness_frame", stream_qos(False, 1)),
            ("reliable_wrench", WrenchStamped, base + "base_frame", sensor_qos()),
        ):  # matches no best effort
            self.node.create_subscription(msg_type, topic, lambda msg, k=key: self._on(k, msg), qos)
        self.pub = self.node.create_publisher(
            Float64MultiArray, "/joint_group_effort_controller/commands", sensor_qos()
        )
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self):
        while self.context.ok():
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except Exception:  # the context shut down under the spin
                return

    def _on(self, key, msg):
        with self.lock:
            self.got[key].append((time.time_ns(), msg))

    def count(self, key) -> int:
        with self.lock:
            return len(self.got[key])

    def last(self, key):
        with self.lock:
            return self.got[key][-1][1] if self.got[key] else None

    def wait(self, predicate, timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        while not predicate():
            assert time.monotonic() < deadline, (
                f"timed out waiting for {what}: {[(k, len(v)) for k, v in self.got.items()]}"
            )
            time.sleep(0.01)

    def command(self, tau):
        from bresa_msgs_py.robot import EffortCommand

        self.pub.publish(EffortCommand(tau).to_msg())

    def close(self):
        import rclpy

        rclpy.shutdown(context=self.context)
        self.thread.join(timeout=2.0)
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()


@pytest.fixture
def sim_process(tmp_path):
    procs = []

    def start(*params):
        log = open(tmp_path / f"sim{len(procs)}.log", "w")
        args = [
            str(BIN / "maze"),
            "--ros-args",
            "-p",
            "mode:=realtime",
            "-p",
            "randomize_spheres:=false",
            *[a for p in params for a in ("-p", p)],
        ]
        proc = subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT, env=_env(), start_new_session=True)
        procs.append((proc, log))
        return proc

    yield start
    for proc, log in procs:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGINT)
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
        log.close()


def test_the_franka_ros2_profile_publishes_what_franka_ros2_does(sim_process):
    sim_process("profile:=franka_ros2")
    probe = Probe()
    try:
        probe.wait(
            lambda: (
                probe.count("franka") > 0
                and probe.count("merged") > 0
                and probe.count("base") > 0
                and probe.count("stiffness") > 0
            ),
            60.0,
            "the profile's topics",
        )
        counts0 = {k: probe.count(k) for k in ("franka", "merged", "base")}
        t0 = time.monotonic()
        probe.wait(lambda: probe.count("merged") >= counts0["merged"] + 30, 10.0, "30 merged joint states")
        merged = (probe.count("merged") - counts0["merged"]) / (time.monotonic() - t0)
        assert 20.0 < merged < 40.0, merged  # joint_state_publisher's 30 Hz timer

        def spacing(key, how=np.min):  # of the stamps of the messages heard (this reader may miss some)
            with probe.lock:
                stamps = [m.header.stamp.sec * 1e9 + m.header.stamp.nanosec for _, m in probe.got[key]]
            return how(np.diff(stamps)) * 1e-9

        assert spacing("franka") < 1.5e-3 and spacing("base") < 1.5e-3  # the 1 kHz update
        assert 25e-3 < spacing("merged", np.median) < 40e-3
        assert probe.count("reliable_wrench") == 0  # a reliable reader never matches the broadcaster's QoS
        state, joint_states = probe.last("franka"), probe.last("merged")
        expected = [f"fr3_joint{i}" for i in range(1, 8)]
        assert list(state.name) == expected and list(joint_states.name) == expected
        assert probe.last("base").header.frame_id == "base"
        assert probe.last("stiffness").header.frame_id == "fr3_link8"
        base, stiffness = probe.last("base").wrench, probe.last("stiffness").wrench
        f_base = np.array([base.force.x, base.force.y, base.force.z])
        f_stiff = np.array([stiffness.force.x, stiffness.force.y, stiffness.force.z])
        assert abs(np.linalg.norm(f_base) - np.linalg.norm(f_stiff)) < 1e-6 + 0.2 * np.linalg.norm(f_base)  # a rotation
    finally:
        probe.close()


def _effort_after_silence(probe, silence: float) -> np.ndarray:
    """Command TAU until the sim applies it, fall silent for ``silence`` s, and return the effort the sim
    applies then (the joint states' effort field: the commanded torque)."""
    probe.wait(lambda: probe.count("franka") > 0 and probe.pub.get_subscription_count() > 0, 60.0, "the sim")

    def applied():
        probe.command(TAU)
        state = probe.last("franka")
        return state is not None and np.allclose(np.array(state.effort), TAU)

    probe.wait(applied, 10.0, "TAU applied")
    silent_from = time.time_ns()
    probe.wait(lambda: probe.got["franka"][-1][0] > silent_from + silence * 1e9, 10.0 + silence, "the silence")
    return np.array(probe.last("franka").effort)


def test_the_franka_ros2_profile_holds_the_last_command_for_ever_and_the_bresa_one_does_not(sim_process):
    sim = sim_process("profile:=franka_ros2")
    probe = Probe()
    try:
        assert np.allclose(_effort_after_silence(probe, 0.5), TAU)  # no timeout: the torque outlives its sender
        os.killpg(sim.pid, signal.SIGINT)
        assert sim.wait(timeout=20) == 0
        sim_process("profile:=bresa", "topics.joint_states:=/franka/joint_states")  # command_timeout 0.1 s
        probe.got["franka"].clear()
        assert np.allclose(_effort_after_silence(probe, 0.5), 0.0)
    finally:
        probe.close()


@pytest.mark.parametrize(
    "param, why",
    [
        ("command_timeout:=0.1", "holds the last command for ever; command_timeout must be 0"),
        ("topics.joint_states:=/joint_states_1khz", "topics.joint_states cannot be set (remap with -r instead)"),
        ("profile:=franka", "profile must be one of bresa, franka_ros2, got 'franka'"),
    ],
)
def test_a_setting_the_profile_cannot_have_stops_the_sim_at_start_up(param, why):
    args = [str(BIN / "maze"), "--ros-args", "-p", "profile:=franka_ros2", "-p", param]
    proc = subprocess.run(args, capture_output=True, text=True, timeout=120, env=_env())
    assert proc.returncode == 2 and why in proc.stderr + proc.stdout, proc.stderr + proc.stdout
