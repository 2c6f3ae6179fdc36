"""The node graph for real: the sim, controller and agent executables as three processes over Fast DDS
(loopback only, a domain of its own), one maze episode in lockstep with the reflex forced by a zero
threshold, the message flow seen by a fourth node (with the sim's /clock), and a clean shutdown."""

import json
import os
import re
import signal
import subprocess
import sys
import threading
import time

import pytest

from graph_test_helpers import BIN, SIM_ARGS, SMALL_MAZE_RUN, GraphProcesses, stop
from ros_domains import ros_domain

DOMAIN_ID = ros_domain(29)
graph = GraphProcesses(DOMAIN_ID)


@pytest.fixture
def listener():
    """A node in the test process counting the graph's event messages."""
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ["ROS_DOMAIN_ID"] = DOMAIN_ID
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock

    from bresa_msgs_py.events import ActionCommand, ActionResult, ReflexEvent
    from bresa_msgs_py.qos import clock_qos, event_qos
    from bresa_msgs_py.topics import message_type

    context = rclpy.Context()
    rclpy.init(context=context)
    node = Node("test_listener", context=context)
    seen = {"action": [], "reflex": [], "result": [], "clock_ns": []}
    executor = SingleThreadedExecutor(context=context)
    node.create_subscription(
        message_type("action"), "/bresa/action", lambda m: seen["action"].append(ActionCommand.from_msg(m)), event_qos()
    )
    seen["controller_subs"] = [
        node.create_subscription(
            message_type("reflex"),
            "/bresa/reflex",
            lambda m: seen["reflex"].append(ReflexEvent.from_msg(m)),
            event_qos(),
        ),
        node.create_subscription(
            message_type("action_result"),
            "/bresa/action_result",
            lambda m: seen["result"].append(ActionResult.from_msg(m)),
            event_qos(),
        ),
    ]
    node.create_subscription(
        Clock, "/clock", lambda m: seen["clock_ns"].append(m.clock.sec * 10**9 + m.clock.nanosec), clock_qos()
    )
    executor.add_node(node)
    seen["context"], seen["executor"] = context, executor
    thread = threading.Thread(target=executor.spin, daemon=True)
    thread.start()
    yield seen
    executor.shutdown(timeout_sec=1.0)
    node.destroy_node()
    rclpy.shutdown(context=context)


def test_three_processes_run_a_lockstep_episode_with_reflexes(tmp_path, listener):
    logs = {name: open(tmp_path / f"{name}.log", "w") for name in ("sim", "controller", "agent")}
    sim = graph.start(
        [str(BIN / "maze"), "--ros-args", "-p", "mode:=lockstep", "-p", "seed:=3", "-p", "thread_priority:=10"],
        logs["sim"],
    )
    controller = graph.start(
        [
            str(BIN / "controller"),
            "--ros-args",
            "-p",
            "max_state_age:=0.0",
            "-p",
            "eps_safe:=0.0",
            "-p",
            "thread_priority:=10",
        ],
        logs["controller"],
    )
    # the listener has matched the controller's reflex and result publishers before the first action can
    # go out (their messages are volatile: one sent before the match is not seen), with a margin for the
    # controller's side of the match
    deadline = time.monotonic() + 60
    while any(sub.get_publisher_count() < 1 for sub in listener["controller_subs"]):
        assert time.monotonic() < deadline and controller.poll() is None, "the listener never matched the controller"
        time.sleep(0.05)
    time.sleep(0.5)
    out = tmp_path / "run"
    sets = [
        "offline.n_tuples=60",
        "agent.pretrain_steps=5",
        "agent.batch_size=16",
        "agent.hidden=[16,16]",
        "agent.learning_starts=2",
        "env.horizon=3",
        "agent.eps_safe=0.0",
    ]  # the controller's threshold
    agent = graph.start(
        [
            str(BIN / "train"),
            "--transport",
            "ros",
            "--task",
            "maze",
            "--method",
            "bresa",
            "--seeds",
            "0",
            "--episodes",
            "1",
            "--out",
            str(out),
            *[a for s in sets for a in ("--set", s)],
        ],
        logs["agent"],
    )
    try:
        assert agent.wait(timeout=240) == 0, (tmp_path / "agent.log").read_text()[-3000:]
        for proc, name in ((sim, "sim"), (controller, "controller")):  # their 1 kHz (main) threads
            log = (tmp_path / f"{name}.log").read_text()
            if "no permission for SCHED_FIFO" not in log:  # root or an rtprio limit: it applies
                assert os.sched_getscheduler(proc.pid) == os.SCHED_FIFO, log[-2000:]
                assert os.sched_getparam(proc.pid).sched_priority == 10
        row = (out / "seed_0" / "episodes.csv").read_text().splitlines()[1].split(",")
        decisions, reflexes = int(row[4]), int(row[5])
        assert decisions == 3 and reflexes == 3  # eps_safe = 0: every action trips the reflex on its first tick
        assert (out / "critic.pt").is_file()
        summary = json.loads((out / "summary.json").read_text())
        assert summary["transport"] == "ros" and summary["runs"][0]["episodes"] == 1
        time.sleep(0.5)
        # the flow: actions out, a reflex and a result back for each, in order of seq
        by_seq = {r.seq: r for r in listener["result"]}
        assert len(listener["reflex"]) >= 3
        for event in listener["reflex"]:
            assert event.risk > 0.0 and by_seq[event.seq].reason == "reflex" and by_seq[event.seq].minor_steps == 0
        # every action was answered (the agent's first may go out before it matches the listener: counted back
        # from the last one seen)
        last = max(a.seq for a in listener["action"])
        assert set(range(last - 3, last + 1)) <= set(by_seq)
        decided = sorted(listener["action"], key=lambda a: a.seq)[-3:]  # after each reflex, pi_rec's: labelled so
        assert [a.recovery for a in decided] == [False, True, True]
        # the lockstep sim's /clock: sim time in whole 1 ms ticks, never going back (resets included)
        clock = listener["clock_ns"]
        assert len(clock) > 10 and all(t % 1_000_000 == 0 for t in clock)
        assert all(b >= a for a, b in zip(clock, clock[1:])) and clock[-1] > clock[0]
    finally:
        codes = stop([sim, controller])
        stop([agent])
        for log in logs.values():
            log.close()
    assert codes == [0, 0], [(tmp_path / f"{n}.log").read_text()[-2000:] for n in ("sim", "controller")]
    assert "Traceback" not in (tmp_path / "controller.log").read_text()


def test_the_agent_survives_the_sim_going_away(tmp_path):
    """Kill the sim mid-episode: the episode ends as failed with its error, the controller lives on, and
    training goes on when the sim is back."""
    logs = {name: open(tmp_path / f"{name}.log", "w") for name in ("sim", "sim2", "controller", "agent")}
    sim, controller = graph.sim_and_controller(logs)
    out = tmp_path / "run"
    sets = [*SMALL_MAZE_RUN, "agent.segment_every=25", "agent.segment_target=continuation"]  # segments ride on results
    agent = graph.start(
        [
            str(BIN / "train"),
            "--transport",
            "ros",
            "--task",
            "maze",
            "--method",
            "bresa",
            "--seeds",
            "0",
            "--episodes",
            "3",
            "--out",
            str(out),
            "--action-timeout",
            "8",
            *[a for s in sets for a in ("--set", s)],
        ],
        logs["agent"],
    )
    sim2 = None
    try:
        deadline = time.monotonic() + 120
        while not re.search(r"critic version \d+ loaded", (tmp_path / "controller.log").read_text()):
            assert time.monotonic() < deadline and agent.poll() is None, (tmp_path / "agent.log").read_text()[-2000:]
            time.sleep(0.2)
        time.sleep(0.3)  # into the first episode
        retries_before = (tmp_path / "agent.log").read_text().count("retrying")
        os.killpg(sim.pid, signal.SIGKILL)
        time.sleep(12.0)  # longer than the 8 s action timeout: the running action cannot finish on a new sim
        assert controller.poll() is None and agent.poll() is None  # neither crashed
        sim2 = graph.start(SIM_ARGS, logs["sim2"])
        code = agent.wait(timeout=180)
        if code != 0:  # the nodes dump every thread's stack into their logs (faulthandler on SIGUSR1)
            for proc in (controller, sim2):
                os.kill(proc.pid, signal.SIGUSR1)
            time.sleep(1.0)
        assert code == 0, "\n".join(
            f"--- {n}.log\n" + (tmp_path / f"{n}.log").read_text()[-6000:] for n in ("agent", "controller", "sim2")
        )
        rows = (out / "seed_0" / "episodes.csv").read_text().splitlines()[1:]
        assert len(rows) == 3
        failed = [i for i, row in enumerate(rows) if "no action result" in row]
        if failed:  # the sim died mid-episode: that episode failed with its error, a later one ran whole
            assert any(row.endswith(",") for row in rows[failed[0] + 1 :]), rows
        else:  # it died between episodes: the reset waited for it
            assert (tmp_path / "agent.log").read_text().count("retrying") > retries_before, rows
        # the controller's segments reached the safety buffer, with their continuations
        import torch

        agent_state = torch.load(out / "seed_0" / "checkpoint.pt", weights_only=False)["agent"]
        buffer, decisions = agent_state["safety_buffer"], len(agent_state["task_buffer"]["reward"])
        assert len(buffer["reward"]) > 60 + decisions and buffer["has_next_action"].sum() > 0  # 60 offline tuples
    finally:
        codes = stop([p for p in (sim2, controller) if p is not None])
        stop([agent, sim])  # the first sim too, if the test failed before it was killed
        for log in logs.values():
            log.close()
    assert codes == [0, 0], [(tmp_path / f"{n}.log").read_text()[-2000:] for n in ("sim2", "controller")]


def test_a_graph_that_does_not_come_back_stops_training_at_its_checkpoint_and_resume_continues(tmp_path):
    """Kill the sim for good: after --graph-timeout the agent stops with exit code 1 (a fault, not bad
    input: exit 2 is for a graph that never came up), the episodes done checkpointed; with the sim back,
    the same command and --resume trains the rest. The same for a model test through the graph."""
    logs = {name: open(tmp_path / f"{name}.log", "w") for name in ("sim", "sim2", "controller", "agent", "agent2")}
    sim, controller = graph.sim_and_controller(logs)
    out = tmp_path / "run"
    command = [
        str(BIN / "train"),
        "--transport",
        "ros",
        "--task",
        "maze",
        "--method",
        "bresa",
        "--seeds",
        "0",
        "--episodes",
        "3",
        "--out",
        str(out),
        "--action-timeout",
        "8",
        "--graph-timeout",
        "6",
        *[a for s in SMALL_MAZE_RUN for a in ("--set", s)],
    ]
    sim2 = agent = None
    try:
        deadline = time.monotonic() + 60  # the nodes up first: the agent's start-up wait is --graph-timeout too
        while "controller up" not in (tmp_path / "controller.log").read_text():
            assert time.monotonic() < deadline, (tmp_path / "controller.log").read_text()[-2000:]
            time.sleep(0.2)
        agent = graph.start(command, logs["agent"])
        deadline = time.monotonic() + 120
        while not re.search(r"critic version \d+ loaded", (tmp_path / "controller.log").read_text()):
            assert time.monotonic() < deadline and agent.poll() is None, (tmp_path / "agent.log").read_text()[-2000:]
            time.sleep(0.2)
        os.killpg(sim.pid, signal.SIGKILL)
        code = agent.wait(timeout=60)  # an action timeout, then a reset's graph timeout
        agent_log = (tmp_path / "agent.log").read_text()
        assert code == 1, agent_log[-3000:]
        assert "the graph did not come back within 6 s" in agent_log and "--resume" in agent_log, agent_log[-3000:]
        assert "Traceback" not in agent_log, agent_log[-3000:]
        assert controller.poll() is None
        import torch

        done = len(torch.load(out / "seed_0" / "checkpoint.pt", weights_only=False)["rows"])  # every 10 otherwise
        assert 1 <= done < 3 and done == len((out / "seed_0" / "episodes.csv").read_text().splitlines()) - 1
        assert f"Stopped after {done} episodes" in agent_log, agent_log[-3000:]

        sim2 = graph.start(SIM_ARGS, logs["sim2"])
        agent = graph.start([*command, "--resume"], logs["agent2"])
        code = agent.wait(timeout=180)
        assert code == 0, (tmp_path / "agent2.log").read_text()[-3000:]
        rows = (out / "seed_0" / "episodes.csv").read_text().splitlines()[1:]
        assert len(rows) == 3

        # a model test through the graph: the same, its episodes kept
        test = [
            str(BIN / "evaluate"),
            "--transport",
            "ros",
            "--run",
            str(out),
            "--seed",
            "0",
            "--episodes",
            "4",
            "--action-timeout",
            "8",
            "--graph-timeout",
            "6",
        ]  # an action runs up to 1.5 s
        agent = graph.start(test, logs["agent"])
        tested = out / "evaluate" / "episodes.csv"
        deadline = time.monotonic() + 120
        while not tested.is_file() or len(tested.read_text().splitlines()) < 2:
            assert time.monotonic() < deadline and agent.poll() is None, (tmp_path / "agent.log").read_text()[-2000:]
            time.sleep(0.1)
        os.killpg(sim2.pid, signal.SIGKILL)
        code = agent.wait(timeout=60)
        agent_log = (tmp_path / "agent.log").read_text()
        assert code == 1 and "test episodes done are kept" in agent_log, agent_log[-3000:]
        kept = [row for row in tested.read_text().splitlines()[1:] if row.endswith(",")]  # no error
        assert 1 <= len(kept) < 4, tested.read_text()
        sim2 = graph.start(SIM_ARGS, logs["sim2"])
        agent = graph.start([*test, "--resume"], logs["agent2"])
        assert agent.wait(timeout=120) == 0, (tmp_path / "agent2.log").read_text()[-3000:]
        rows = tested.read_text().splitlines()[1:]
        assert rows[: len(kept)] == kept and len(rows) == 4  # kept; the one the kill broke off ran again
        assert all(row.endswith(",") for row in rows), rows
    finally:
        codes = stop([p for p in (sim2, controller) if p is not None])
        stop([p for p in (agent, sim) if p is not None])
        for log in logs.values():
            log.close()
    assert codes == [0, 0], [(tmp_path / f"{n}.log").read_text()[-2000:] for n in ("sim2", "controller")]


def test_ctrl_c_stops_a_training_through_the_graph_saying_where_it_can_go_on(tmp_path):
    """SIGINT to the agent (a terminal's Ctrl-C, or the launcher's): exit 130, no traceback, and before the
    first checkpoint it says that a rerun starts over (``bresa launch`` then gives no resume hint)."""
    logs = {name: open(tmp_path / f"{name}.log", "w") for name in ("sim", "controller", "agent")}
    sim, controller = graph.sim_and_controller(logs)
    agent = graph.start(
        [
            str(BIN / "train"),
            "--transport",
            "ros",
            "--task",
            "maze",
            "--method",
            "bresa",
            "--seeds",
            "0",
            "--episodes",
            "50",
            "--out",
            str(tmp_path / "run"),
            *[a for s in [*SMALL_MAZE_RUN, "checkpoint_every=100"] for a in ("--set", s)],
        ],
        logs["agent"],
    )
    try:
        deadline = time.monotonic() + 180
        while "episode 1:" not in (tmp_path / "agent.log").read_text():
            assert time.monotonic() < deadline and agent.poll() is None, (tmp_path / "agent.log").read_text()[-2000:]
            time.sleep(0.2)
        os.killpg(agent.pid, signal.SIGINT)
        code = agent.wait(timeout=60)
        agent_log = (tmp_path / "agent.log").read_text()
        assert code == 130 and "no checkpoint yet (the first after 100 episodes)" in agent_log, agent_log[-3000:]
        assert "Traceback" not in agent_log, agent_log[-3000:]
    finally:
        stop([controller, sim, agent])
        for log in logs.values():
            log.close()


def test_dry_run_commands_zero_and_publishes_its_torques(tmp_path, listener):
    """Dry run: the controller's torques go to the side topic; the command topic carries zeros."""
    from geometry_msgs.msg import WrenchStamped
    from rclpy.node import Node
    from std_msgs.msg import Float64MultiArray

    from bresa_msgs_py.qos import event_qos, sensor_qos
    from bresa_msgs_py.robot import Wrench

    logs = {name: open(tmp_path / f"{name}.log", "w") for name in ("sim", "controller")}
    sim = graph.start([str(BIN / "maze"), "--ros-args", "-p", "mode:=realtime"], logs["sim"])
    controller = graph.start(
        [str(BIN / "controller"), "--ros-args", "-p", "reflex:=false", "-p", "dry_run:=true"], logs["controller"]
    )
    context = listener["context"]
    node = Node("dry_run_probe", context=context)
    got = {"dry": [], "cmd": []}
    node.create_subscription(
        Float64MultiArray, "/bresa/controller/effort_dry_run", lambda m: got["dry"].append(list(m.data)), sensor_qos()
    )
    node.create_subscription(
        Float64MultiArray,
        "/joint_group_effort_controller/commands",
        lambda m: got["cmd"].append(list(m.data)),
        sensor_qos(),
    )
    push = node.create_publisher(WrenchStamped, "/sim/perturbation", event_qos())
    listener["executor"].add_node(node)
    try:
        deadline = time.monotonic() + 60
        while len(got["dry"]) < 200 or push.get_subscription_count() < 1:  # the sim hears the push
            assert time.monotonic() < deadline, (tmp_path / "controller.log").read_text()[-2000:]
            time.sleep(0.1)
        import numpy as np

        push.publish(Wrench(0, "world", np.array([0.0, 15.0, 0.0]), np.zeros(3)).to_msg())  # the arm moves
        time.sleep(1.5)
        dry, cmd = np.array(got["dry"][-1500:]), np.array(got["cmd"][-1500:])
        assert np.abs(cmd).max() == 0.0  # nothing is commanded
        assert np.abs(dry).max() > 0.05  # the impedance law pushes back
    finally:
        listener["executor"].remove_node(node)
        node.destroy_node()
        codes = stop([sim, controller])
        for log in logs.values():
            log.close()
    assert codes == [0, 0], [(tmp_path / f"{n}.log").read_text()[-2000:] for n in ("sim", "controller")]


def test_a_misspelt_agent_parameter_is_a_clear_error_and_writes_nothing(tmp_path):
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=ros_domain(30))
    out = tmp_path / "run"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "bresa_agent.cli",
            "train",
            "--transport",
            "ros",
            "--task",
            "maze",
            "--method",
            "bresa",
            "--out",
            str(out),
            "--ros-args",
            "-p",
            "topics.wrnech:=/ft",
        ],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
    )
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "unknown parameter of bresa_agent: topics.wrnech" in proc.stderr and "topics.wrench" in proc.stderr
    assert not out.exists()


def test_the_agent_checks_the_nodes_env_against_its_run(tmp_path):
    """The controller runs the trajectory at 0.1 m/s and its reflex at eps_safe 0.3: training a run whose
    config says 0.05 and 0.45 is refused (its config.yaml would not say what ran); a model test runs in the
    nodes' env and at the controller's threshold, and says so."""
    logs = {name: open(tmp_path / f"{name}.log", "w") for name in ("sim", "controller")}
    sim = graph.start([str(BIN / "maze"), "--ros-args", "-p", "mode:=lockstep"], logs["sim"])
    controller = graph.start(
        [str(BIN / "controller"), "--ros-args", "-p", "max_state_age:=0.0", "-p", "speed:=0.1", "-p", "eps_safe:=0.3"],
        logs["controller"],
    )
    small = [
        "offline.n_tuples=60",
        "agent.pretrain_steps=5",
        "agent.batch_size=16",
        "agent.hidden=[16,16]",
        "agent.learning_starts=2",
        "env.horizon=2",
    ]
    sets = [a for s in small for a in ("--set", s)]
    try:
        out = tmp_path / "graph_run"
        proc = subprocess.run(
            [str(BIN / "train"), "--transport", "ros", "--task", "maze", "--method", "bresa", "--out", str(out), *sets],
            capture_output=True,
            text=True,
            timeout=180,
            env=graph.env(),
        )
        assert proc.returncode == 2, proc.stdout + proc.stderr
        assert "speed: 0.1 in the node, 0.05 in the run" in proc.stderr and not out.exists()
        assert "eps_safe: 0.3 in the node, 0.45 in the run" in proc.stderr
        run = tmp_path / "run"  # trained in this process at 0.05 m/s, then tested through the graph
        subprocess.run(
            [
                str(BIN / "train"),
                "--task",
                "maze",
                "--method",
                "bresa",
                "--episodes",
                "1",
                "--out",
                str(run),
                "--no-plots",
                *sets,
            ],
            check=True,
            capture_output=True,
            timeout=300,
            env=graph.env(),
        )
        proc = subprocess.run(
            [str(BIN / "evaluate"), "--transport", "ros", "--run", str(run), "--episodes", "1", "--record", "0"],
            capture_output=True,
            text=True,
            timeout=300,
            env=graph.env(),
        )
        assert proc.returncode == 0, proc.stdout + proc.stderr
        assert "eps_safe 0.3 (the controller's), env.speed=0.1 (the graph's nodes)" in proc.stdout
        # named by the nodes' env and threshold, as `--eps-safe 0.3 --set env.speed=0.1` names a test in this
        # process: the run's own model test (evaluate.json) is not overwritten by a test in another env
        result = json.loads((run / "evaluate_eps0.3_speed0.1.json").read_text())
        assert result["graph_env"] == {"speed": 0.1} and result["runs"] == 1 and not (run / "evaluate.json").exists()
        assert result["eps_safe"] == result["graph_eps_safe"] == 0.3
        # a --resume of this test resumes it only in the same nodes' env
        meta = json.loads((run / "evaluate_eps0.3_speed0.1" / "meta.json").read_text())
        assert meta["graph_env"] == {"speed": 0.1} and meta["eps_safe"] == 0.3
    finally:
        codes = stop([sim, controller])
        for log in logs.values():
            log.close()
    assert codes == [0, 0]
