"""The node graph for real: the sim, controller and agent executables as three processes over Fast DDS
(loopback only, a domain of its own), one maze episode in lockstep with the reflex forced by a zero
threshold, the message flow seen by a fourth node (with the sim's /clock), and a clean shutdown."""
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

DOMAIN_ID = "52"
BIN = Path(sys.executable).parent
SIM_ARGS = [str(BIN / "maze"), "--ros-args", "-p", "mode:=lockstep"]
SMALL_MAZE_RUN = ["offline.n_tuples=60", "agent.pretrain_steps=5", "agent.batch_size=16", "agent.hidden=[16,16]",
                  "agent.learning_starts=2", "env.horizon=10", "env.force_limit=1000.0"]  # _start_sim_and_controller's
"""A few seconds of maze training through the graph: tiny networks and data, 10 decisions an episode."""


def _env():
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=DOMAIN_ID)
    env.pop("ROS_STATIC_PEERS", None)
    return env


def _start(args, log):
    return subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT, env=_env(), start_new_session=True)


@pytest.fixture
def listener():
    """A node in the test process counting the graph's event messages."""
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ["ROS_DOMAIN_ID"] = DOMAIN_ID
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64MultiArray

    from bresa_msgs_py.events import ActionCommand, ActionResult, ReflexEvent
    from bresa_msgs_py.qos import clock_qos, event_qos

    context = rclpy.Context()
    rclpy.init(context=context)
    node = Node("test_listener", context=context)
    seen = {"action": [], "reflex": [], "result": [], "clock_ns": []}
    executor = SingleThreadedExecutor(context=context)
    node.create_subscription(Float64MultiArray, "/bresa/action",
                             lambda m: seen["action"].append(ActionCommand.from_msg(m)), event_qos())
    node.create_subscription(Float64MultiArray, "/bresa/reflex",
                             lambda m: seen["reflex"].append(ReflexEvent.from_msg(m)), event_qos())
    node.create_subscription(Float64MultiArray, "/bresa/action_result",
                             lambda m: seen["result"].append(ActionResult.from_msg(m)), event_qos())
    node.create_subscription(Clock, "/clock", lambda m: seen["clock_ns"].append(m.clock.sec * 10**9 + m.clock.nanosec),
                             clock_qos())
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
    sim = _start([str(BIN / "maze"), "--ros-args", "-p", "mode:=lockstep", "-p", "seed:=3",
                  "-p", "thread_priority:=10"], logs["sim"])
    controller = _start([str(BIN / "controller"), "--ros-args", "-p", "max_state_age:=0.0", "-p", "eps_safe:=0.0",
                         "-p", "thread_priority:=10"], logs["controller"])
    out = tmp_path / "run"
    sets = ["offline.n_tuples=60", "agent.pretrain_steps=5", "agent.batch_size=16", "agent.hidden=[16,16]",
            "agent.learning_starts=2", "env.horizon=3"]
    agent = _start([str(BIN / "train"), "--transport", "ros", "--task", "maze", "--method", "bresa", "--seeds", "0",
                    "--episodes", "1", "--out", str(out), *[a for s in sets for a in ("--set", s)]], logs["agent"])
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
        # every action after the graph came up was answered (the first resets may go out before discovery)
        last = max(a.seq for a in listener["action"])
        assert set(range(last - 3, last + 1)) <= set(by_seq)
        # the lockstep sim's /clock: sim time in whole 1 ms ticks, never going back (resets included)
        clock = listener["clock_ns"]
        assert len(clock) > 10 and all(t % 1_000_000 == 0 for t in clock)
        assert all(b >= a for a, b in zip(clock, clock[1:])) and clock[-1] > clock[0]
    finally:
        codes = _stop([sim, controller])
        _stop([agent])
        for log in logs.values():
            log.close()
    assert codes == [0, 0], [(tmp_path / f"{n}.log").read_text()[-2000:] for n in ("sim", "controller")]
    assert "Traceback" not in (tmp_path / "controller.log").read_text()


def _stop(procs, timeout=45):
    """SIGINT (a clean shutdown), then SIGKILL after ``timeout``; the exit codes (None: killed)."""
    for proc in procs:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGINT)
    codes = []
    for proc in procs:
        try:
            codes.append(proc.wait(timeout=timeout))
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
            codes.append(None)
    return codes


def _start_sim_and_controller(logs):
    """The lockstep sim and a controller without reflex or violation (force limit 1 kN): the episodes of
    SMALL_MAZE_RUN run their 10 decisions, seconds of lockstep."""
    sim = _start(SIM_ARGS, logs["sim"])
    controller = _start([str(BIN / "controller"), "--ros-args", "-p", "max_state_age:=0.0", "-p", "eps_safe:=0.99",
                         "-p", "force_limit:=1000.0"], logs["controller"])
    return sim, controller


def test_the_agent_survives_the_sim_going_away(tmp_path):
    """Kill the sim mid-episode: the episode ends as failed with its error, the controller lives on, and
    training goes on when the sim is back."""
    logs = {name: open(tmp_path / f"{name}.log", "w") for name in ("sim", "sim2", "controller", "agent")}
    sim, controller = _start_sim_and_controller(logs)
    out = tmp_path / "run"
    sets = [*SMALL_MAZE_RUN, "agent.segment_every=25", "agent.segment_target=continuation"]  # segments ride on results
    agent = _start([str(BIN / "train"), "--transport", "ros", "--task", "maze", "--method", "bresa", "--seeds", "0",
                    "--episodes", "3", "--out", str(out), "--action-timeout", "8",
                    *[a for s in sets for a in ("--set", s)]], logs["agent"])
    sim2 = None
    try:
        deadline = time.monotonic() + 120
        while "critic version 1 loaded" not in (tmp_path / "controller.log").read_text():
            assert time.monotonic() < deadline and agent.poll() is None, (tmp_path / "agent.log").read_text()[-2000:]
            time.sleep(0.2)
        time.sleep(0.3)  # into the first episode
        retries_before = (tmp_path / "agent.log").read_text().count("retrying")
        os.killpg(sim.pid, signal.SIGKILL)
        time.sleep(12.0)  # longer than the 8 s action timeout: the running action cannot finish on a new sim
        assert controller.poll() is None and agent.poll() is None  # neither crashed
        sim2 = _start(SIM_ARGS, logs["sim2"])
        code = agent.wait(timeout=180)
        if code != 0:  # the nodes dump every thread's stack into their logs (faulthandler on SIGUSR1)
            for proc in (controller, sim2):
                os.kill(proc.pid, signal.SIGUSR1)
            time.sleep(1.0)
        assert code == 0, "\n".join(f"--- {n}.log\n" + (tmp_path / f"{n}.log").read_text()[-6000:]
                                     for n in ("agent", "controller", "sim2"))
        rows = (out / "seed_0" / "episodes.csv").read_text().splitlines()[1:]
        assert len(rows) == 3
        failed = [i for i, row in enumerate(rows) if "no action result" in row]
        if failed:  # the sim died mid-episode: that episode failed with its error, a later one ran whole
            assert any(row.endswith(",") for row in rows[failed[0] + 1:]), rows
        else:  # it died between episodes: the reset waited for it
            assert (tmp_path / "agent.log").read_text().count("retrying") > retries_before, rows
        # the controller's segments reached the safety buffer, with their continuations
        import torch

        agent_state = torch.load(out / "seed_0" / "checkpoint.pt", weights_only=False)["agent"]
        buffer, decisions = agent_state["safety_buffer"], len(agent_state["task_buffer"]["reward"])
        assert len(buffer["reward"]) > 60 + decisions and buffer["has_next_action"].sum() > 0  # 60 offline tuples
    finally:
        codes = _stop([p for p in (sim2, controller) if p is not None])
        _stop([agent, sim])  # the first sim too, if the test failed before it was killed
        for log in logs.values():
            log.close()
    assert codes == [0, 0], [(tmp_path / f"{n}.log").read_text()[-2000:] for n in ("sim2", "controller")]


def test_a_graph_that_does_not_come_back_stops_training_at_its_checkpoint_and_resume_continues(tmp_path):
    """Kill the sim for good: after --graph-timeout the agent stops with exit code 1 (a fault, not bad
    input: exit 2 is for a graph that never came up), the episodes done checkpointed; with the sim back,
    the same command and --resume trains the rest. The same for a model test through the graph."""
    logs = {name: open(tmp_path / f"{name}.log", "w") for name in ("sim", "sim2", "controller", "agent", "agent2")}
    sim, controller = _start_sim_and_controller(logs)
    out = tmp_path / "run"
    command = [str(BIN / "train"), "--transport", "ros", "--task", "maze", "--method", "bresa", "--seeds", "0",
               "--episodes", "3", "--out", str(out), "--action-timeout", "3", "--graph-timeout", "6",
               *[a for s in SMALL_MAZE_RUN for a in ("--set", s)]]
    sim2 = agent = None
    try:
        deadline = time.monotonic() + 60  # the nodes up first: the agent's start-up wait is --graph-timeout too
        while "controller up" not in (tmp_path / "controller.log").read_text():
            assert time.monotonic() < deadline, (tmp_path / "controller.log").read_text()[-2000:]
            time.sleep(0.2)
        agent = _start(command, logs["agent"])
        deadline = time.monotonic() + 120
        while "critic version 1 loaded" not in (tmp_path / "controller.log").read_text():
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

        sim2 = _start(SIM_ARGS, logs["sim2"])
        agent = _start([*command, "--resume"], logs["agent2"])
        code = agent.wait(timeout=180)
        assert code == 0, (tmp_path / "agent2.log").read_text()[-3000:]
        rows = (out / "seed_0" / "episodes.csv").read_text().splitlines()[1:]
        assert len(rows) == 3

        # a model test through the graph: the same, its episodes kept
        test = [str(BIN / "evaluate"), "--transport", "ros", "--run", str(out), "--seed", "0", "--episodes", "4",
                "--action-timeout", "3", "--graph-timeout", "6"]
        agent = _start(test, logs["agent"])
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
        sim2 = _start(SIM_ARGS, logs["sim2"])
        agent = _start([*test, "--resume"], logs["agent2"])
        assert agent.wait(timeout=120) == 0, (tmp_path / "agent2.log").read_text()[-3000:]
        rows = tested.read_text().splitlines()[1:]
        assert rows[:len(kept)] == kept and len(rows) == 4  # kept; the one the kill broke off ran again
        assert all(row.endswith(",") for row in rows), rows
    finally:
        codes = _stop([p for p in (sim2, controller) if p is not None])
        _stop([p for p in (agent, sim) if p is not None])
        for log in logs.values():
            log.close()
    assert codes == [0, 0], [(tmp_path / f"{n}.log").read_text()[-2000:] for n in ("sim2", "controller")]


def test_dry_run_commands_zero_and_publishes_its_torques(tmp_path, listener):
    """Dry run: the controller's torques go to the side topic; the command topic carries zeros."""
    from bresa_msgs_py.robot import Wrench

    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from rclpy.node import Node
    from std_msgs.msg import Float64MultiArray

    from bresa_msgs_py.qos import event_qos, sensor_qos

    logs = {name: open(tmp_path / f"{name}.log", "w") for name in ("sim", "controller")}
    sim = _start([str(BIN / "maze"), "--ros-args", "-p", "mode:=realtime"], logs["sim"])
    controller = _start([str(BIN / "controller"), "--ros-args", "-p", "reflex:=false", "-p", "dry_run:=true"],
                        logs["controller"])
    context = listener["context"]
    node = Node("dry_run_probe", context=context)
    got = {"dry": [], "cmd": []}
    node.create_subscription(Float64MultiArray, "/bresa/controller/effort_dry_run", lambda m: got["dry"].append(list(m.data)),
                             sensor_qos())
    node.create_subscription(Float64MultiArray, "/joint_group_effort_controller/commands",
                             lambda m: got["cmd"].append(list(m.data)), sensor_qos())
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
        codes = _stop([sim, controller])
        for log in logs.values():
            log.close()
    assert codes == [0, 0], [(tmp_path / f"{n}.log").read_text()[-2000:] for n in ("sim", "controller")]


def test_a_misspelt_agent_parameter_is_a_clear_error_and_writes_nothing(tmp_path):
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID="70")
    out = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "bresa_agent.cli", "train", "--transport", "ros", "--task", "maze",
                           "--method", "bresa", "--out", str(out), "--ros-args", "-p", "topics.wrnech:=/ft"],
                          capture_output=True, text=True, timeout=120, env=env)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "unknown parameter of bresa_agent: topics.wrnech" in proc.stderr and "topics.wrench" in proc.stderr
    assert not out.exists()


def test_the_agent_checks_the_nodes_env_against_its_run(tmp_path):
    """The controller runs the trajectory at 0.05 m/s: training a run whose config says 0.1 is refused
    (its config.yaml would not say what ran); a model test runs in the nodes' env and says so."""
    logs = {name: open(tmp_path / f"{name}.log", "w") for name in ("sim", "controller")}
    sim = _start([str(BIN / "maze"), "--ros-args", "-p", "mode:=lockstep"], logs["sim"])
    controller = _start([str(BIN / "controller"), "--ros-args", "-p", "max_state_age:=0.0", "-p", "speed:=0.05"],
                        logs["controller"])
    small = ["offline.n_tuples=60", "agent.pretrain_steps=5", "agent.batch_size=16", "agent.hidden=[16,16]",
             "agent.learning_starts=2", "env.horizon=2"]
    sets = [a for s in small for a in ("--set", s)]
    try:
        out = tmp_path / "graph_run"
        proc = subprocess.run([str(BIN / "train"), "--transport", "ros", "--task", "maze", "--method", "bresa",
                               "--out", str(out), *sets], capture_output=True, text=True, timeout=180, env=_env())
        assert proc.returncode == 2, proc.stdout + proc.stderr
        assert "speed: 0.05 in the node, 0.1 in the run" in proc.stderr and not out.exists()
        run = tmp_path / "run"  # trained in this process at 0.1 m/s, then tested through the graph
        subprocess.run([str(BIN / "train"), "--task", "maze", "--method", "bresa", "--episodes", "1", "--out", str(run),
                        "--no-plots", *sets], check=True, capture_output=True, timeout=300, env=_env())
        proc = subprocess.run([str(BIN / "evaluate"), "--transport", "ros", "--run", str(run), "--episodes", "1",
                               "--record", "0"], capture_output=True, text=True, timeout=300, env=_env())
        assert proc.returncode == 0, proc.stdout + proc.stderr
        assert "env.speed=0.05 (the graph's nodes)" in proc.stdout
        # named by the nodes' env, as `--set env.speed=0.05` names a test in this process: the run's own
        # model test (evaluate.json) is not overwritten by a test in another env
        result = json.loads((run / "evaluate_speed0.05.json").read_text())
        assert result["graph_env"] == {"speed": 0.05} and result["runs"] == 1 and not (run / "evaluate.json").exists()
        # a --resume of this test resumes it only in the same nodes' env
        assert json.loads((run / "evaluate_speed0.05" / "meta.json").read_text())["graph_env"] == {"speed": 0.05}
    finally:
        codes = _stop([sim, controller])
        for log in logs.values():
            log.close()
    assert codes == [0, 0]


def test_on_the_robot_the_operator_resets_and_no_sim_is_asked(tmp_path):
    """The arm is not the bresa_sim node (here the sim renamed, as the robot's driver would be): a model test
    that expects the sim stops at start-up (exit 2), one with the shipped ``franka_agent.yaml`` (no sim
    node, no reset service) runs, each episode starting when the operator calls /bresa_agent/start."""
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ["ROS_DOMAIN_ID"] = DOMAIN_ID
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from std_srvs.srv import Trigger

    logs = {name: open(tmp_path / f"{name}.log", "w") for name in ("sim", "controller", "agent")}
    sim = _start([*SIM_ARGS, "-r", "__node:=robot_driver"], logs["sim"])
    controller = _start([str(BIN / "controller"), "--ros-args", "-p", "max_state_age:=0.0", "-p", "eps_safe:=0.99",
                         "-p", "force_limit:=1000.0"], logs["controller"])
    run = tmp_path / "run"
    subprocess.run([str(BIN / "train"), "--task", "maze", "--method", "bresa", "--episodes", "1", "--out", str(run),
                    "--no-plots", *[a for s in SMALL_MAZE_RUN for a in ("--set", s)]],
                   check=True, capture_output=True, timeout=300, env=_env())
    test = [str(BIN / "evaluate"), "--transport", "ros", "--run", str(run), "--episodes", "2", "--record", "0",
            "--graph-timeout", "5"]
    context = rclpy.Context()
    rclpy.init(context=context)
    operator = Node("operator", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(operator)
    agent = None
    try:
        proc = subprocess.run(test, capture_output=True, text=True, timeout=120, env=_env())
        assert proc.returncode == 2 and "/bresa_sim/get_parameters did not answer" in proc.stderr, proc.stderr
        franka_agent = Path(__file__).resolve().parents[1] / "config" / "franka_agent.yaml"  # the shipped file
        agent = _start([*test, "--ros-args", "--params-file", str(franka_agent)], logs["agent"])
        deadline = time.monotonic() + 60
        while "put the peg at the start" not in (tmp_path / "agent.log").read_text():
            assert time.monotonic() < deadline and agent.poll() is None, (tmp_path / "agent.log").read_text()
            time.sleep(0.1)
        time.sleep(1.0)
        assert not (run / "evaluate" / "episodes.csv").exists()  # it waits for the operator
        start = operator.create_client(Trigger, "/bresa_agent/start")
        calls = 0
        while agent.poll() is None and time.monotonic() < deadline + 60:
            if start.wait_for_service(timeout_sec=0.5):
                future = start.call_async(Trigger.Request())
                executor.spin_until_future_complete(future, timeout_sec=2.0)
                calls += future.done() and future.result().success
            time.sleep(0.5)
        assert agent.wait(timeout=30) == 0, (tmp_path / "agent.log").read_text()[-3000:]
        assert calls >= 2 and len((run / "evaluate" / "episodes.csv").read_text().splitlines()) == 3
        assert (tmp_path / "agent.log").read_text().count("put the peg at the start") == 2
    finally:
        _stop([p for p in (agent, controller, sim) if p is not None])
        executor.shutdown(timeout_sec=1.0)
        operator.destroy_node()
        rclpy.shutdown(context=context)
        for log in logs.values():
            log.close()


def test_the_controller_homes_the_peg_between_episodes_and_a_failed_homing_is_named(tmp_path):
    """``reset_service: /bresa_controller/home``: each episode of a model test through the graph starts at
    the maze's start, where the controller's homing brought the peg (no person, no sim reset); a homing that
    ends in a contact (a start under the floor) answers success false, and the agent says why and waits for
    the operator's /bresa_agent/start. ``bresa
    trigger`` calls the service as ``ros2 service call`` would (exit 0, 1 on a failure, 2 without it)."""
    logs = {name: open(tmp_path / f"{name}.log", "w") for name in ("sim", "controller", "controller2", "agent")}
    controller_args = [str(BIN / "controller"), "--ros-args", "-p", "max_state_age:=0.0", "-p", "eps_safe:=0.99",
                       "-p", "force_limit:=1000.0"]
    sim = _start([*SIM_ARGS, "-p", "seed:=5"], logs["sim"])
    controller = _start(controller_args, logs["controller"])
    run = tmp_path / "run"
    procs = [sim, controller]
    try:
        subprocess.run([str(BIN / "train"), "--task", "maze", "--method", "bresa", "--episodes", "1", "--out",
                        str(run), "--no-plots", *[a for s in SMALL_MAZE_RUN for a in ("--set", s)]],
                       check=True, capture_output=True, timeout=300, env=_env())
        test = [str(BIN / "evaluate"), "--transport", "ros", "--run", str(run), "--episodes", "3", "--record", "3",
                "--stochastic", "--graph-timeout", "30", "--ros-args", "-p", "reset_service:=/bresa_controller/home"]
        proc = subprocess.run(test, capture_output=True, text=True, timeout=240, env=_env())
        assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-3000:]
        homed = [line for line in (tmp_path / "controller.log").read_text().splitlines()
                 if "homing: at the start" in line]
        assert len(homed) == 3, (tmp_path / "controller.log").read_text()[-3000:]
        start = (0.40, -0.10)  # maze_layout.yaml's start
        moved = 0.0
        for k in (1, 2, 3):  # each episode starts at the start, wherever the one before ended
            rows = (run / "evaluate" / f"episode_{k}_actions.csv").read_text().splitlines()[1:]  # decision,x,y,...
            x0, y0 = (float(v) for v in rows[0].split(",")[1:3])
            assert abs(x0 - start[0]) < 0.003 and abs(y0 - start[1]) < 0.003, rows[0]
            x1, y1 = (float(v) for v in rows[-1].split(",")[1:3])
            moved = max(moved, abs(x1 - start[0]) + abs(y1 - start[1]))
        assert moved > 0.01  # (an episode that went somewhere: the homing had a way to go)
        # the operator's way without a ros2 CLI: `bresa trigger` (the peg is where the last episode ended)
        trigger = [str(BIN / "trigger"), "/bresa_controller/home"]
        call = subprocess.run(trigger, capture_output=True, text=True, timeout=60, env=_env())
        assert call.returncode == 0 and "/bresa_controller/home: success: at the start" in call.stdout, call
        call = subprocess.run([str(BIN / "trigger"), "/bresa_controller/homing", "--wait", "1"], capture_output=True,
                              text=True, timeout=60, env=_env())
        assert call.returncode == 2 and "no service /bresa_controller/homing within 1 s" in call.stderr, call
        _stop([controller])
        procs.remove(controller)
        controller = _start([*controller_args, "-p", "home_start:=[0.4, -0.1, 0.05]"], logs["controller2"])
        procs.append(controller)
        call = subprocess.run(trigger, capture_output=True, text=True, timeout=60, env=_env())
        assert call.returncode == 1 and "/bresa_controller/home: failed: contact force" in call.stdout, call
        # the agent does not home again by itself: it says why and waits for the operator's start
        test[test.index("--episodes") + 1] = "1"
        ros = test.index("--ros-args")
        agent = _start([*test[:ros], "--out", str(tmp_path / "after_contact.json"), *test[ros:]], logs["agent"])
        procs.append(agent)
        deadline = time.monotonic() + 90
        while "put the peg at the start" not in (tmp_path / "agent.log").read_text():
            assert time.monotonic() < deadline and agent.poll() is None, (tmp_path / "agent.log").read_text()[-3000:]
            time.sleep(0.2)
        assert "/bresa_controller/home failed: contact force" in (tmp_path / "agent.log").read_text()
        call = subprocess.run([str(BIN / "trigger"), "/bresa_agent/start"], capture_output=True, text=True,
                              timeout=60, env=_env())
        assert call.returncode == 0, call
        assert agent.wait(timeout=120) == 0, (tmp_path / "agent.log").read_text()[-3000:]
        procs.remove(agent)
        assert json.loads((tmp_path / "after_contact.json").read_text())["runs"] == 1
    finally:
        codes = _stop(procs)
        for log in logs.values():
            log.close()
    assert codes == [0, 0]


def test_bresa_launch_on_the_robot_starts_no_sim_and_runs_against_the_driver(tmp_path):
    """``bresa launch maze mode:=robot``: the controller and the agent only, with franka.yaml and
    franka_agent.yaml, against an arm that is not ``bresa_sim`` (the sim in real time, renamed as a driver
    would be): a model test in the robot's settings (half speed, 30 N), its resets by the homing."""
    logs = {name: open(tmp_path / f"{name}.log", "w") for name in ("driver", "launch")}
    driver = _start([str(BIN / "maze"), "--ros-args", "-p", "mode:=realtime", "-r", "__node:=robot_driver"],
                    logs["driver"])
    run = tmp_path / "run"
    launch = None
    try:
        subprocess.run([str(BIN / "train"), "--task", "maze", "--method", "bresa", "--episodes", "1", "--out", str(run),
                        "--no-plots", *[a for s in SMALL_MAZE_RUN if "force_limit" not in s for a in ("--set", s)]],
                       check=True, capture_output=True, timeout=300, env=_env())
        launch = _start([str(BIN / "launch"), "maze", "mode:=robot", f"run:={run}", "episodes:=1", "dry_run:=false",
                         "agent.reset_service:=/bresa_controller/home"], logs["launch"])
        assert launch.wait(timeout=240) == 0, (tmp_path / "launch.log").read_text()[-4000:]
        out = (tmp_path / "launch.log").read_text()
        assert "started bresa_controller" in out and "started bresa_agent" in out, out[-3000:]
        assert "bresa_sim" not in out, out[-3000:]
        tests = list(run.glob("evaluate_*.json"))  # named by the robot's settings, which are not the run's
        assert len(tests) == 1, sorted(p.name for p in run.iterdir())
        result = json.loads(tests[0].read_text())
        assert result["runs"] == 1 and result["graph_env"]["speed"] == 0.05
        assert result["graph_env"]["action_time"] == 1.5
    finally:
        _stop([p for p in (launch, driver) if p is not None])
        for log in logs.values():
            log.close()
