"""``bresa preflight`` against the sim's ``franka_ros2`` profile, as installed executables in processes of their own
over Fast DDS on this module's domain (loopback only): it passes with the shipped franka.yaml, and each check,
made to fail once (the 30 Hz merge, wrong names, a reliable subscription of the best-effort wrench, no effort
controller, a skewed clock, a mirrored push), fails with its line; bad input is exit 2."""

import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Callable

import pytest
import yaml

from ros_domains import ros_domain

DOMAIN_ID = ros_domain(26)
BIN = Path(sys.executable).parent
FRANKA_YAML = Path(__file__).resolve().parents[1] / "config" / "franka.yaml"
FAST = ["--sample-time", "1", "--min-rate", "100", "--min-wrench-rate", "100", "--max-clock-offset", "0.05"]
"""A second of listening, and thresholds that tell the sim's 1 kHz from a 30 Hz stream and a 0.5 s skew from a
synchronised clock on a loaded machine, where the sim (no real-time driver) falls behind its 1 kHz and the
middleware's receipt behind the stamps; the defaults (990 Hz, half of max_state_age) are test_preflight.py's."""


def _env() -> dict:
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=DOMAIN_ID)
    env.pop("ROS_STATIC_PEERS", None)
    return env


def _start(args, log) -> subprocess.Popen:
    return subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT, env=_env(), start_new_session=True)


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGINT)
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    """The sim as franka_ros2 presents the arm, in real time (a push lasts 1 s, so that one reads as held), and the
    torque guard beside it, as on the robot PC."""
    logs = tmp_path_factory.mktemp("driver")
    log, guard_log = open(logs / "sim.log", "w"), open(logs / "guard.log", "w")
    guard = _start([str(BIN / "torque_guard")], guard_log)
    proc = _start(
        [
            str(BIN / "maze"),
            "--ros-args",
            "-p",
            "mode:=realtime",
            "-p",
            "randomize_spheres:=false",
            "-p",
            "profile:=franka_ros2",
            "-p",
            "perturbation_duration:=1.0",
        ],
        log,
    )
    yield proc
    _stop(proc)
    _stop(guard)
    log.close()
    guard_log.close()


def _params(tmp_path, **changes) -> Path:
    """franka.yaml with ``changes`` (``topics__joint_states`` for topics.joint_states) in its section."""
    params = yaml.safe_load(FRANKA_YAML.read_text())
    section = params["/bresa_controller"]["ros__parameters"]
    for key, value in changes.items():
        *path, last = key.split("__")
        target = section
        for part in path:
            target = target[part]
        target[last] = value
    out = tmp_path / "franka.yaml"
    out.write_text(yaml.safe_dump(params))
    return out


def _preflight(params_file, *args, timeout=90) -> subprocess.CompletedProcess:
    return subprocess.run(
        [str(BIN / "bresa"), "preflight", "--params-file", str(params_file), *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=_env(),
    )


def _line(out: str, name: str) -> str:
    lines = [line for line in out.splitlines() if re.match(rf"(PASS|FAIL|SKIP) {name}: ", line)]
    assert len(lines) == 1, out
    return lines[0]


CHECKS = (
    "joint-state rate",
    "joint names",
    "wrench rate",
    "wrench frame",
    "clock offset",
    "joint-state QoS",
    "wrench QoS",
    "effort controller",
    "torque guard",
    "wrench sign",
)


def test_preflight_passes_against_the_profiles_sim_with_the_shipped_franka_yaml(sim, tmp_path):
    """Every check passes, the push test skipped and said so."""
    proc = _preflight(FRANKA_YAML, *FAST, "--skip-push")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    for name in CHECKS[:-1]:
        assert _line(proc.stdout, name).startswith("PASS"), proc.stdout
    assert "fr3_joint1, fr3_joint2" in _line(proc.stdout, "joint names")
    assert "'base' (world axes)" in _line(proc.stdout, "wrench frame")
    assert re.search(r"/_?bresa_torque_guard\w* subscribes", _line(proc.stdout, "torque guard"))
    assert _line(proc.stdout, "wrench sign").startswith("SKIP wrench sign: skipped (--skip-push)")
    assert "0 fail, 1 skipped" in proc.stdout.splitlines()[-1]


@pytest.mark.parametrize(
    "changes, args, name, expected",
    [
        ({"topics__joint_states": "/joint_states"}, [], "joint-state rate", r"/joint_states: (2\d|3\d) Hz"),
        ({"joint_names": [f"panda_joint{i}" for i in range(1, 8)]}, [], "joint names", r"lacks \['panda_joint1'"),
        ({"wrench_best_effort": False}, [], "wrench QoS", r"is best effort, the controller's subscription \(reliable"),
        (  # (a subscriber is waited for until --discovery-timeout)
            {},
            ["--effort-topic", "/effort_controller/commands", "--discovery-timeout", "4"],
            "effort controller",
            "no subscriber on /effort_",
        ),
        ({"topics__effort_commands": "/joint_group_effort_controller/commands"}, [], "torque guard", "bypass"),
    ],
    ids=["30-hz-merge", "panda-names", "reliable-wrench", "no-effort-controller", "past-the-guard"],
)
def test_each_check_fails_where_the_driver_is_not_what_the_params_file_expects(
    sim, tmp_path, changes, args, name, expected
):
    proc = _preflight(_params(tmp_path, **changes), *FAST, "--skip-push", *args)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    line = _line(proc.stdout, name)
    assert line.startswith(f"FAIL {name}: ") and re.search(expected, line) and "; fix: " in line, line
    failed = [n for n in CHECKS if _line(proc.stdout, n).startswith("FAIL")]
    assert failed == [name], proc.stdout  # the one check, not its neighbours: the reliable wrench is still heard


class _Node:
    """A node of this process on the module's domain, spun in a thread."""

    def __init__(self):
        os.environ.update(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=DOMAIN_ID)
        import rclpy

        self.rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node("preflight_test", context=self.context)

    def reset_sim(self) -> None:
        """/sim/reset: the arm home and still (a push has set it moving: it would knock the next push's baseline)."""
        from rclpy.executors import SingleThreadedExecutor
        from std_srvs.srv import Trigger

        client = self.node.create_client(Trigger, "/sim/reset")
        assert client.wait_for_service(timeout_sec=60.0), "no /sim/reset"
        executor = SingleThreadedExecutor(context=self.context)
        executor.add_node(self.node)
        future = client.call_async(Trigger.Request())
        executor.spin_until_future_complete(future, timeout_sec=10.0)
        assert future.done() and future.result().success, future.result()
        executor.remove_node(self.node)
        executor.shutdown()

    def close(self):
        self.rclpy.shutdown(context=self.context)
        self.node.destroy_node()


def test_a_skewed_clock_fails_the_clock_offset(sim, tmp_path):
    """Joint states stamped 0.5 s behind this host's clock (a driver's host whose clock is off)."""
    from sensor_msgs.msg import JointState

    from bresa_msgs_py.qos import sensor_qos

    test = _Node()
    pub = test.node.create_publisher(JointState, "/skewed/joint_states", sensor_qos())
    stop = threading.Event()

    def publish():
        msg = JointState(name=[f"fr3_joint{i}" for i in range(1, 8)], position=[0.0] * 7, velocity=[0.0] * 7)
        while not stop.is_set():
            ns = time.time_ns() - 500_000_000
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)
            pub.publish(msg)
            time.sleep(0.005)

    thread = threading.Thread(target=publish, daemon=True)
    thread.start()
    try:
        proc = _preflight(_params(tmp_path, topics__joint_states="/skewed/joint_states"), *FAST, "--skip-push")
    finally:
        stop.set()
        thread.join(timeout=5)
        test.close()
    assert proc.returncode == 1, proc.stdout + proc.stderr
    line = _line(proc.stdout, "clock offset")
    assert line.startswith("FAIL") and re.search(r"stamps 5\d\d\.\d ms behind this host's clock", line), line
    assert "chrony" in line
    assert _line(proc.stdout, "joint names").startswith("PASS")


MIRRORED_WRENCH = "/mirrored/wrench"


def _mirror(test: "_Node") -> Callable[[], None]:
    """A driver that reads the push mirrored: the sim's wrench, negated, on ``MIRRORED_WRENCH`` (the node spun in
    a thread); returns what stops it."""
    from geometry_msgs.msg import WrenchStamped
    from rclpy.executors import SingleThreadedExecutor

    from bresa_msgs_py.qos import sensor_qos

    pub = test.node.create_publisher(WrenchStamped, MIRRORED_WRENCH, sensor_qos(1, best_effort=True))

    def negate(msg):
        for v in (msg.wrench.force, msg.wrench.torque):
            v.x, v.y, v.z = -v.x, -v.y, -v.z
        pub.publish(msg)

    source = yaml.safe_load(FRANKA_YAML.read_text())["/bresa_controller"]["ros__parameters"]["topics"]["wrench"]
    test.node.create_subscription(WrenchStamped, source, negate, sensor_qos(1, best_effort=True))
    executor = SingleThreadedExecutor(context=test.context)
    executor.add_node(test.node)
    thread = threading.Thread(target=executor.spin, daemon=True)
    thread.start()

    def stop():
        executor.shutdown(timeout_sec=2.0)
        thread.join(timeout=5)

    return stop


@pytest.mark.parametrize("mirrored, status", [(False, "PASS"), (True, "FAIL")], ids=["plus-x", "mirrored"])
def test_the_guided_push_reads_the_sign(sim, tmp_path, mirrored, status):
    """The person's push, here the sim's perturbation of +10 N on the peg once the prompt is out: read toward
    +x it passes; read as -x, by a driver that mirrors the wrench (the sim's, negated on the way), it fails.
    The same push both times: a push toward -x instead would meet the start's end wall within a few tens of
    ms, which takes the push, and leave the reading a margin that a loaded host's timing can eat."""
    from geometry_msgs.msg import WrenchStamped

    test = _Node()
    test.reset_sim()
    pub = test.node.create_publisher(WrenchStamped, "/sim/perturbation", 10)
    stop_mirror = _mirror(test) if mirrored else (lambda: None)
    params = _params(tmp_path, topics__wrench=MIRRORED_WRENCH) if mirrored else FRANKA_YAML
    proc = subprocess.Popen(
        [
            str(BIN / "bresa"),
            "preflight",
            "--params-file",
            str(params),
            *FAST,
            "--push-timeout",
            "10",
            "--push-hold",
            "0.03",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=_env(),
        start_new_session=True,
    )
    out = []
    try:
        deadline = time.monotonic() + 60
        while pub.get_subscription_count() == 0:
            assert time.monotonic() < deadline, "no sim on /sim/perturbation"
            time.sleep(0.05)
        for line in proc.stdout:
            out.append(line)
            if line.startswith("PUSH"):
                assert "toward +x of the wrench's frame 'base'" in line
                push = WrenchStamped()
                push.wrench.force.x = 10.0
                pub.publish(push)
        assert proc.wait(timeout=30) == (0 if status == "PASS" else 1), "".join(out)
    finally:
        _stop(proc)
        stop_mirror()
        test.close()
    line = _line("".join(out), "wrench sign")
    assert line.startswith(status), line
    if status == "FAIL":
        assert "mirrored" in line and "negate" in line


@pytest.mark.parametrize(
    "content, args, message",
    [
        (None, [], "no params file"),
        ("/bresa_sim:\n  ros__parameters:\n    mode: realtime\n", [], "no /bresa_controller (or /**) section"),
        ("/bresa_controller:\n  ros__parameters:\n    eps_safe: 2.0\n", [], "eps_safe must be in [0, 1]"),
        ("/bresa_controller:\n  ros__parameters:\n    wrench_best_efort: true\n", [], "wrench_best_efort"),
        ("/bresa_controller:\n  ros__parameters: {}\n", ["--push-force", "0"], "push_force must be > 0"),
        ("/bresa_controller:\n  ros__parameters: {}\n", ["--sample-time", "0"], "--sample-time must be > 0"),
    ],
    ids=["no-file", "no-section", "bad-value", "misspelt", "bad-threshold", "bad-option"],
)
def test_bad_input_is_exit_2_with_one_line(tmp_path, content, args, message):
    path = tmp_path / "params.yaml"
    if content is not None:
        path.write_text(content)
    proc = _preflight(path, *args, "--discovery-timeout", "0", timeout=60)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert message in proc.stderr and "Traceback" not in proc.stderr, proc.stderr
