"""The torque guard on the robot path, against the sim's franka_ros2 profile (whose effort input holds the last
command for ever, as JointGroupEffortController does): the controller (with the shipped franka.yaml) drives an
action through the guard, then dies (SIGKILL), hangs (SIGSTOP), has its commands stop (its joint states cut
off: the controller is alive and well, its commands just stop coming, as when its host loses the network) or
shuts down cleanly (SIGINT), mid-action. The torque at the effort controller's input (the sim's record of each
command it took, stamped on its arrival) is zero within 10 ms and stays zero (10 ms plus the lateness the same
record shows just before the fault, where a loaded machine delivers the 1 kHz commands late: ``host_lag``). Without the guard the same
SIGKILL leaves the action's torque on the arm: the check that these tests can fail. Processes of their own
over Fast DDS on this module's domain (loopback only).

The joint states and the wrench reach the controller through a relay (``bresa_agent.faults.link``: the network between the
robot's PC and the controller's host), so that the sim never sends to the process under fault. Fast DDS's
shared-memory transport makes a sender lock a mutex inside the receiver's port; a receiver stopped or killed
while it holds that mutex makes each send to it wait out Fast DDS's interprocess lock timeout
(``BOOST_INTERPROCESS_TIMEOUT_WHEN_LOCKING_DURATION_MS`` in its ``thirdparty/boost/include/boostconfig.hpp``),
in the sender's thread (rmw_fastrtps publishes synchronously). The sim is one Python thread that publishes
and takes the effort commands, so a send to the faulted controller held the guard's zero in the sim's
reader for that long. The driver it stands for publishes from threads of their own (realtime_tools'
RealtimePublisher) and reaches a controller on another host over UDP, where no send waits on the receiver."""

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from bresa_agent.faults import link

from graph_test_helpers import BIN, GraphProcesses, stop
from ros_domains import ros_domain

DOMAIN_ID = ros_domain(33)
graph = GraphProcesses(DOMAIN_ID)
FRANKA_YAML = Path(__file__).resolve().parents[2] / "bresa_controller" / "config" / "franka.yaml"
ZERO_WITHIN_S = 0.010
ACTION_TORQUE = 1e-3
"""N m: the fault comes mid-action, once the torque at the arm is over this (holding on target it is ~0): the
torque that the effort controller goes on applying, without the guard, after the SIGKILL."""


class Operator:
    """The test's node: sends the action, hears the merged /joint_states (30 Hz, its effort: the torque the sim
    applies) and the action results. Two participants, as the relay is: the one that hears the sim takes
    nothing from the controller (a controller stopped in mid-send holds the port it sends into)."""

    def __init__(self):
        os.environ.update(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=DOMAIN_ID)
        os.environ.pop("ROS_STATIC_PEERS", None)
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from sensor_msgs.msg import JointState

        from bresa_msgs_py.qos import event_qos, stream_qos
        from bresa_msgs_py.topics import message_type

        self.context, self.sim_context = rclpy.Context(), rclpy.Context()
        for context in (self.context, self.sim_context):
            rclpy.init(context=context)
        self.node = rclpy.create_node("operator", context=self.context)
        self.sim_node = rclpy.create_node("operator_states", context=self.sim_context)
        self.lock = threading.Lock()
        self.states: list[tuple[int, np.ndarray]] = []
        self.results: list = []
        self.sim_node.create_subscription(JointState, "/joint_states", self._on_state, stream_qos(True, 10))
        self.node.create_subscription(
            message_type("action_result"), "/bresa/action_result", self._on_result, event_qos()
        )
        self.pub_action = self.node.create_publisher(message_type("action"), "/bresa/action", event_qos())
        self.executors, self.threads = [], []
        for node in (self.node, self.sim_node):
            executor = SingleThreadedExecutor(context=node.context)
            executor.add_node(node)
            self.executors.append(executor)
            self.threads.append(threading.Thread(target=self._spin, args=(executor, node.context), daemon=True))
            self.threads[-1].start()

    @staticmethod
    def _spin(executor, context):
        while context.ok():
            try:
                executor.spin_once(timeout_sec=0.05)
            except Exception:  # the context shut down under the spin
                return

    def _on_state(self, msg):
        with self.lock:
            self.states.append((msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec, np.array(msg.effort)))

    def _on_result(self, msg):
        from bresa_msgs_py.events import ActionResult

        with self.lock:
            self.results.append(ActionResult.from_msg(msg))

    def wait(self, predicate, timeout: float, what: str, procs=()) -> None:
        deadline = time.monotonic() + timeout
        while not predicate():
            assert time.monotonic() < deadline, f"timed out waiting for {what}"
            assert all(p.poll() is None for p in procs), f"a process exited while waiting for {what}"
            time.sleep(0.01)

    def effort_since(self, ns: int) -> list[np.ndarray]:
        with self.lock:
            return [e for t, e in self.states if t >= ns]

    def torque_now(self, ns: int) -> float:
        """N m: the largest joint torque of the latest /joint_states stamped at or after ``ns`` (0 before one)."""
        with self.lock:
            return float(np.abs(self.states[-1][1]).max()) if self.states and self.states[-1][0] >= ns else 0.0

    def send_action(self):
        from bresa_msgs_py.events import ActionCommand

        self.pub_action.publish(ActionCommand(1, np.array([0.03, 0.0]), 1000.0, 1000.0, False).to_msg())

    def close(self):
        import rclpy

        for node, executor, thread in zip((self.node, self.sim_node), self.executors, self.threads):
            rclpy.shutdown(context=node.context)
            thread.join(timeout=2.0)
            executor.shutdown(timeout_sec=1.0)
            node.destroy_node()


def host_lag(commands, t_fault: int) -> float:
    """s: how late this host delivered the 1 kHz commands in the second before the fault (the longest gap
    between two commands the sim took, less the 1 ms tick): the 10 ms budget holds where the chain keeps time
    (the robot's real-time host, where this is ~0); on a loaded machine every path there, the guard's
    included, runs this much late."""
    arrivals = np.array([t for t, _ in commands if t_fault - 1_000_000_000 <= t <= t_fault], dtype=np.int64)
    return max(0.0, float(np.diff(arrivals).max()) * 1e-9 - 0.001) if len(arrivals) > 1 else 0.0


def _wait_log(path: Path, text: str, proc, timeout: float = 120.0) -> None:
    deadline = time.monotonic() + timeout
    while text not in path.read_text():
        assert time.monotonic() < deadline and proc.poll() is None, path.read_text()[-3000:]
        time.sleep(0.05)


def _fault(fault: str, controller, link) -> int:
    """Inflict ``fault``; its wall-clock time (ns)."""
    now = time.time_ns()
    if fault == "sigkill":
        os.kill(controller.pid, signal.SIGKILL)
    elif fault == "sigstop":
        os.kill(controller.pid, signal.SIGSTOP)
    elif fault == "silence":
        os.kill(link.pid, signal.SIGUSR1)
    else:
        os.killpg(controller.pid, signal.SIGINT)  # a clean shutdown
    return now


def _check_guard_participants(operator) -> None:
    """The guard's input reader is best-effort (it acknowledges nothing to the controller) and on another
    DDS participant than its output writer (whose port the effort controller's acknowledgements go to):
    a controller stopped in mid-send holds its receiving port (``torque_guard_node``'s docstring)."""
    from rclpy.qos import ReliabilityPolicy

    from bresa_controller.torque_guard import INPUT_TOPIC, OUTPUT_TOPIC

    node = operator.node
    operator.wait(
        lambda: node.get_subscriptions_info_by_topic(INPUT_TOPIC) and node.get_publishers_info_by_topic(OUTPUT_TOPIC),
        30.0,
        "the guard's reader and writer",
    )
    (reader,) = node.get_subscriptions_info_by_topic(INPUT_TOPIC)
    (writer,) = node.get_publishers_info_by_topic(OUTPUT_TOPIC)
    assert reader.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT, reader.qos_profile
    assert writer.qos_profile.reliability == ReliabilityPolicy.RELIABLE, writer.qos_profile
    # an endpoint's GID begins with its participant's GUID prefix (12 bytes)
    assert bytes(reader.endpoint_gid[:12]) != bytes(writer.endpoint_gid[:12]), (reader, writer)


def _run(tmp_path, fault: str, guard: bool):
    """The rig, an action, ``fault`` mid-action; (fault ns, the commands the sim took [(ns, max |tau|)], the
    torques it applied from 0.5 s after the fault on, the logs)."""
    names = ("sim", "guard", "link", "controller")
    logs = {name: open(tmp_path / f"{name}.log", "w") for name in names}
    procs: dict[str, subprocess.Popen] = {}
    operator = None
    try:
        procs["sim"] = graph.start(
            [
                str(BIN / "maze"),
                "--ros-args",
                "-p",
                "profile:=franka_ros2",
                "-p",
                "mode:=realtime",
                "-p",
                "randomize_spheres:=false",
                "-p",
                f"stats_path:={tmp_path / 'sim.json'}",
            ],
            logs["sim"],
        )
        controller = [
            str(BIN / "controller"),
            "--ros-args",
            "--params-file",
            str(FRANKA_YAML),
            "-p",
            "dry_run:=false",
            "-p",
            "reflex:=false",
            "-p",
            "thread_priority:=0",
            "-p",
            "max_state_age:=0.0",
            "-p",
            "max_wrench_age:=0.0",
            "-p",
            "speed:=0.01",
            "-p",
            "action_time:=10.0",
            "-p",
            "force_limit:=1000.0",
        ]
        if guard:
            procs["guard"] = graph.start([str(BIN / "torque_guard")], logs["guard"])
        else:  # straight to the effort controller, as franka.yaml sent it before the guard
            controller += ["-p", "topics.effort_commands:=/joint_group_effort_controller/commands"]
        procs["link"] = graph.start([sys.executable, "-m", "bresa_agent.faults.link"], logs["link"])
        controller += [arg for remap in link.CONTROLLER_REMAP for arg in ("-p", remap)]
        procs["controller"] = graph.start(controller, logs["controller"])
        _wait_log(tmp_path / "controller.log", "controller up", procs["controller"])
        if guard:
            _wait_log(tmp_path / "guard.log", "torque guard up", procs["guard"])
        operator = Operator()
        up = time.time_ns()
        operator.wait(
            lambda: any(np.any(e != 0) for e in operator.effort_since(up)),
            60.0,
            "the controller's holding torque at the arm",
            procs.values(),
        )

        # the sim sends to the relay alone (once the test's node has discovered the controller's readers)
        def readers(topic):
            return {i.node_name for i in operator.node.get_subscriptions_info_by_topic(topic)}

        operator.wait(
            lambda: all(readers(t) for t in link.TARGETS) and all(link.NODE_NAME in readers(t) for t in link.SOURCES),
            30.0,
            "the controller's and the relay's readers",
        )
        for topic in link.SOURCES:
            assert readers(topic) == {link.NODE_NAME}, (topic, readers(topic))
        if guard:
            _check_guard_participants(operator)
        # /bresa/action is volatile: an action sent before the controller's reader matched is lost for good
        operator.wait(
            lambda: operator.pub_action.get_subscription_count() > 0,
            60.0,
            "the controller's /bresa/action subscription",
            procs.values(),
        )
        operator.send_action()
        sent = time.time_ns()
        operator.wait(
            lambda: operator.torque_now(sent) > ACTION_TORQUE or operator.results,
            30.0,
            f"the action's torque at the arm (over {ACTION_TORQUE} N m)",
            procs.values(),
        )
        assert not operator.results, f"the action ended before its torque reached the arm: {operator.results}"
        t_fault = _fault(fault, procs["controller"], procs.get("link"))
        operator.wait(
            lambda: len(operator.effort_since(t_fault + 500_000_000)) >= 3,
            30.0,
            "0.5 s after the fault",
            [procs["sim"]],
        )
        applied = operator.effort_since(t_fault + 500_000_000)
        os.killpg(procs["sim"].pid, signal.SIGINT)  # (its record of the commands is written at its exit)
        assert procs["sim"].wait(timeout=30) == 0
        commands = json.loads((tmp_path / "sim.json").read_text())["commands"]
        return t_fault, commands, applied, {n: (tmp_path / f"{n}.log") for n in names}
    finally:
        if "controller" in procs and procs["controller"].poll() is None and fault == "sigstop":
            os.kill(procs["controller"].pid, signal.SIGKILL)
        stop([p for p in procs.values() if p.poll() is None])
        if operator is not None:
            operator.close()
        for log in logs.values():
            log.close()


@pytest.mark.parametrize("fault", ["sigkill", "sigstop", "silence", "sigint"])
def test_with_the_guard_a_stale_torque_is_zero_within_10_ms_and_stays_zero(tmp_path, fault):
    t_fault, commands, applied, logs = _run(tmp_path, fault, guard=True)
    # the effort controller applies its last command: the torque is zero for good from the zero that follows
    # the last non-zero command on
    last = max(i for i, (_, tau) in enumerate(commands) if tau != 0.0)
    assert last + 1 < len(commands), f"no zero after the last torque: {commands[-5:]}"
    zero_from = commands[last + 1][0]
    # a clean shutdown: the controller's last commands are its own, the torque ends 10 ms after them
    since = commands[last][0] if fault == "sigint" else t_fault
    latency = (zero_from - since) * 1e-9
    lag = host_lag(commands, t_fault)
    assert latency <= ZERO_WITHIN_S + lag, (
        fault,
        latency,
        lag,
        [(t - t_fault, tau) for t, tau in commands[last - 3 : last + 3]],
    )
    print(f"{fault}: zero {1e3 * latency:.1f} ms after the fault, host lag {1e3 * lag:.1f} ms")
    assert latency <= 0.1  # (a guard that zeroes only at its repeat would not pass, however late the host)
    assert commands[last][0] - t_fault < 0.5e9  # (no torque long after the fault)
    assert all(np.all(e == 0.0) for e in applied)  # what the arm gets, 0.5 s on
    assert "zero torque commanded" in logs["guard"].read_text()


def test_without_the_guard_the_effort_controller_holds_a_dead_controllers_torque(tmp_path):
    t_fault, commands, applied, _ = _run(tmp_path, "sigkill", guard=False)
    after = [tau for t, tau in commands if t > t_fault]
    assert not any(tau == 0.0 for tau in after)  # no zero ever comes: the check above would fail
    last = (after or [tau for t, tau in commands if t <= t_fault])[-1]  # the last command the sim took
    assert last > 1e-3
    # the action's last torque, 0.5 s after its controller died
    assert all(np.abs(e).max() == pytest.approx(last) for e in applied), (last, applied)
