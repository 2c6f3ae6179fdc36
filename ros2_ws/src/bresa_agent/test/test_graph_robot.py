"""The node graph against a robot instead of the sim node (here the sim under its ``franka_ros2`` profile, renamed
as the Franka driver would be: franka_ros2's topics, QoS, frames and FR3 joint names, and an effort input that
holds the last command for ever): episodes started by the operator, resets by the controller's homing, and
``bresa launch maze mode:=robot`` with the shipped franka.yaml; processes over Fast DDS on a domain of their own
(loopback only)."""

import json
import os
import subprocess
import time
from pathlib import Path

from graph_test_helpers import BIN, SIM_ARGS, SMALL_MAZE_RUN, GraphProcesses, franka_driver_args, stop
from ros_domains import ros_domain

DOMAIN_ID = ros_domain(32)
graph = GraphProcesses(DOMAIN_ID)


def _test_dir(run: Path) -> Path:
    """The model test's directory in ``run``: ``evaluate``, or named after the controller's env settings where
    they are not the run's (the controller's defaults against maze.yaml's)."""
    dirs = [p for p in run.glob("evaluate*") if p.is_dir()]
    assert len(dirs) == 1, sorted(p.name for p in run.iterdir())
    return dirs[0]


SIM_SPEED = ["env.speed=0.1", "env.action_time=0.75"]
"""A run trained at the sim's earlier reference speed, twice franka.yaml's (which is maze.yaml's): the robot's
settings differ from this run's, and its model test on the robot is in the robot's."""

DRIVER = [*SIM_ARGS, "-p", "profile:=franka_ros2"]
"""The lockstep sim as franka_ros2 presents the arm."""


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
    sim = graph.start([*DRIVER, "-r", "__node:=robot_driver"], logs["sim"])
    controller = graph.start(
        [
            str(BIN / "controller"),
            "--ros-args",
            "-p",
            "max_state_age:=0.0",
            "-p",
            "eps_safe:=0.99",
            "-p",
            "force_limit:=1000.0",
            *franka_driver_args(),
        ],
        logs["controller"],
    )
    run = tmp_path / "run"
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
            *[a for s in SMALL_MAZE_RUN for a in ("--set", s)],
        ],
        check=True,
        capture_output=True,
        timeout=300,
        env=graph.env(),
    )
    test = [
        str(BIN / "evaluate"),
        "--transport",
        "ros",
        "--run",
        str(run),
        "--episodes",
        "2",
        "--record",
        "0",
        "--graph-timeout",
        "5",
    ]
    context = rclpy.Context()
    rclpy.init(context=context)
    operator = Node("operator", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(operator)
    agent = None
    try:
        proc = subprocess.run(test, capture_output=True, text=True, timeout=120, env=graph.env())
        assert proc.returncode == 2 and "/bresa_sim/get_parameters did not answer" in proc.stderr, proc.stderr
        franka_agent = Path(__file__).resolve().parents[1] / "config" / "franka_agent.yaml"  # the shipped file
        agent = graph.start([*test, "--ros-args", "--params-file", str(franka_agent)], logs["agent"])
        deadline = time.monotonic() + 60
        while "put the peg at the start" not in (tmp_path / "agent.log").read_text():
            assert time.monotonic() < deadline and agent.poll() is None, (tmp_path / "agent.log").read_text()
            time.sleep(0.1)
        time.sleep(1.0)
        assert not list(run.glob("evaluate*/episodes.csv"))  # it waits for the operator
        start = operator.create_client(Trigger, "/bresa_agent/start")
        calls = 0
        while agent.poll() is None and time.monotonic() < deadline + 60:
            if start.wait_for_service(timeout_sec=0.5):
                future = start.call_async(Trigger.Request())
                executor.spin_until_future_complete(future, timeout_sec=2.0)
                calls += future.done() and future.result().success
            time.sleep(0.5)
        assert agent.wait(timeout=30) == 0, (tmp_path / "agent.log").read_text()[-3000:]
        assert calls >= 2 and len(_test_dir(run).joinpath("episodes.csv").read_text().splitlines()) == 3
        assert (tmp_path / "agent.log").read_text().count("put the peg at the start") == 2
    finally:
        stop([p for p in (agent, controller, sim) if p is not None])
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
    controller_args = [
        str(BIN / "controller"),
        "--ros-args",
        "-p",
        "max_state_age:=0.0",
        "-p",
        "eps_safe:=0.99",
        "-p",
        "force_limit:=1000.0",
        *franka_driver_args(),
    ]
    sim = graph.start([*DRIVER, "-p", "seed:=5"], logs["sim"])
    controller = graph.start(controller_args, logs["controller"])
    run = tmp_path / "run"
    procs = [sim, controller]
    try:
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
                *[a for s in SMALL_MAZE_RUN for a in ("--set", s)],
            ],
            check=True,
            capture_output=True,
            timeout=300,
            env=graph.env(),
        )
        test = [
            str(BIN / "evaluate"),
            "--transport",
            "ros",
            "--run",
            str(run),
            "--episodes",
            "3",
            "--record",
            "3",
            "--stochastic",
            "--graph-timeout",
            "30",
            "--ros-args",
            "-p",
            "reset_service:=/bresa_controller/home",
        ]
        proc = subprocess.run(test, capture_output=True, text=True, timeout=240, env=graph.env())
        assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-3000:]
        homed = [
            line for line in (tmp_path / "controller.log").read_text().splitlines() if "homing: at the start" in line
        ]
        assert len(homed) == 3, (tmp_path / "controller.log").read_text()[-3000:]
        start = (0.40, -0.10)  # maze_layout.yaml's start
        moved = 0.0
        for k in (1, 2, 3):  # each episode starts at the start, wherever the one before ended
            rows = (_test_dir(run) / f"episode_{k}_actions.csv").read_text().splitlines()[1:]  # decision,x,y,...
            x0, y0 = (float(v) for v in rows[0].split(",")[1:3])
            assert abs(x0 - start[0]) < 0.003 and abs(y0 - start[1]) < 0.003, rows[0]
            x1, y1 = (float(v) for v in rows[-1].split(",")[1:3])
            moved = max(moved, abs(x1 - start[0]) + abs(y1 - start[1]))
        assert moved > 0.01  # (an episode that went somewhere: the homing had a way to go)
        # the operator's way without a ros2 CLI: `bresa trigger` (the peg is where the last episode ended)
        trigger = [str(BIN / "trigger"), "/bresa_controller/home"]
        call = subprocess.run(trigger, capture_output=True, text=True, timeout=60, env=graph.env())
        assert call.returncode == 0 and "/bresa_controller/home: success: at the start" in call.stdout, call
        call = subprocess.run(
            [str(BIN / "trigger"), "/bresa_controller/homing", "--wait", "1"],
            capture_output=True,
            text=True,
            timeout=60,
            env=graph.env(),
        )
        assert call.returncode == 2 and "no service /bresa_controller/homing within 1 s" in call.stderr, call
        stop([controller])
        procs.remove(controller)
        controller = graph.start([*controller_args, "-p", "home_start:=[0.4, -0.1, 0.05]"], logs["controller2"])
        procs.append(controller)
        deadline = time.monotonic() + 120  # (its start-up on a loaded machine can outlast trigger's 10 s wait)
        while "controller up" not in (tmp_path / "controller2.log").read_text():
            assert time.monotonic() < deadline and controller.poll() is None, (tmp_path / "controller2.log").read_text()
            time.sleep(0.1)
        call = subprocess.run(trigger, capture_output=True, text=True, timeout=60, env=graph.env())
        assert call.returncode == 1 and "/bresa_controller/home: failed: contact force" in call.stdout, call
        # the agent does not home again by itself: it says why and waits for the operator's start
        test[test.index("--episodes") + 1] = "1"
        ros = test.index("--ros-args")
        agent = graph.start([*test[:ros], "--out", str(tmp_path / "after_contact.json"), *test[ros:]], logs["agent"])
        procs.append(agent)
        deadline = time.monotonic() + 90
        while "put the peg at the start" not in (tmp_path / "agent.log").read_text():
            assert time.monotonic() < deadline and agent.poll() is None, (tmp_path / "agent.log").read_text()[-3000:]
            time.sleep(0.2)
        assert "/bresa_controller/home failed: contact force" in (tmp_path / "agent.log").read_text()
        call = subprocess.run(
            [str(BIN / "trigger"), "/bresa_agent/start"], capture_output=True, text=True, timeout=60, env=graph.env()
        )
        assert call.returncode == 0, call
        assert agent.wait(timeout=120) == 0, (tmp_path / "agent.log").read_text()[-3000:]
        procs.remove(agent)
        assert json.loads((tmp_path / "after_contact.json").read_text())["runs"] == 1
    finally:
        codes = stop(procs)
        for log in logs.values():
            log.close()
    assert codes == [0, 0]


def test_bresa_launch_on_the_robot_starts_no_sim_and_runs_against_the_driver(tmp_path):
    """``bresa launch maze mode:=robot``: the torque guard, the controller and the agent, with the shipped
    franka.yaml (unchanged but ``dry_run:=false``) and franka_agent.yaml, against an arm that is not ``bresa_sim``
    (the sim in real time under its franka_ros2 profile, renamed as a driver would be): a model test in the
    robot's settings where they are not the run's (a run trained at ``SIM_SPEED``, franka.yaml's speed and
    action time are maze.yaml's), its resets by the homing, the controller ticking on the 1 kHz joint states
    (on the 30 Hz /joint_states it would tick 30 times a second)."""
    logs = {name: open(tmp_path / f"{name}.log", "w") for name in ("driver", "launch")}
    driver = graph.start(
        [
            str(BIN / "maze"),
            "--ros-args",
            "-p",
            "mode:=realtime",
            "-p",
            "profile:=franka_ros2",
            "-r",
            "__node:=robot_driver",
        ],
        logs["driver"],
    )
    run = tmp_path / "run"
    launch = None
    try:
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
                *[a for s in SMALL_MAZE_RUN if "force_limit" not in s for a in ("--set", s)],
                *[a for s in SIM_SPEED for a in ("--set", s)],
            ],
            check=True,
            capture_output=True,
            timeout=300,
            env=graph.env(),
        )
        stats = tmp_path / "controller.json"
        launch = graph.start(
            [
                str(BIN / "launch"),
                "maze",
                "mode:=robot",
                f"run:={run}",
                "episodes:=1",
                "dry_run:=false",
                "agent.reset_service:=/bresa_controller/home",
                f"controller.stats_path:={stats}",
            ],
            logs["launch"],
        )
        started = time.monotonic()
        assert launch.wait(timeout=240) == 0, (tmp_path / "launch.log").read_text()[-4000:]
        ran = time.monotonic() - started
        out = (tmp_path / "launch.log").read_text()
        assert "started bresa_controller" in out and "started bresa_agent" in out, out[-3000:]
        assert "started bresa_torque_guard" in out and "torque guard down" in out, out[-3000:]
        ticks = json.loads(stats.read_text())["ticks"]
        assert ticks > 100 * ran, (ticks, ran)  # /franka/joint_states: not the 30 Hz /joint_states
        assert "bresa_sim" not in out, out[-3000:]
        tests = list(run.glob("evaluate_*.json"))  # named by the robot's settings, which are not the run's
        assert len(tests) == 1 and not (run / "evaluate.json").exists(), sorted(p.name for p in run.iterdir())
        result = json.loads(tests[0].read_text())
        assert result["runs"] == 1
        from bresa_agent.graph.node_specs import robot_parameters

        franka = robot_parameters("bresa_controller")  # the test ran in the robot's settings, which it names
        assert result["graph_env"] == {key: franka[key] for key in ("speed", "action_time")}, result["graph_env"]
    finally:
        stop([p for p in (launch, driver) if p is not None])
        for log in logs.values():
            log.close()
