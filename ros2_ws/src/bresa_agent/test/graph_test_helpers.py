"""The node graph's processes for the graph tests: the installed executables started in a session of their
own on a DDS domain of the test module's (loopback only), and stopped as Ctrl-C stops them."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

BIN = Path(sys.executable).parent
SIM_ARGS = [str(BIN / "maze"), "--ros-args", "-p", "mode:=lockstep"]
FRANKA_YAML = Path(__file__).resolve().parents[2] / "bresa_controller" / "config" / "franka.yaml"
DRIVER_KEYS = ("topics.joint_states", "topics.wrench", "wrench_best_effort", "joint_names", "world_frames")
"""The entries of the shipped franka.yaml that say how franka_ros2 talks (its topics, QoS, frames, joint names)."""


def franka_driver_args() -> list[str]:
    """``-p`` arguments for a controller of franka_ros2's interfaces, as the shipped franka.yaml sets them (the
    sim's ``profile:=franka_ros2`` offers them); its other settings stay the controller's defaults."""
    import yaml

    from bresa_agent.graph.node_specs import yaml_literal
    from bresa_agent.yaml_values import dotted

    params = dotted(yaml.safe_load(FRANKA_YAML.read_text())["/bresa_controller"]["ros__parameters"])
    return [a for key in DRIVER_KEYS for a in ("-p", f"{key}:={yaml_literal(params[key])}")]


SMALL_MAZE_RUN = [
    "offline.n_tuples=60",
    "agent.pretrain_steps=5",
    "agent.batch_size=16",
    "agent.hidden=[16,16]",
    "agent.learning_starts=2",
    "env.horizon=10",
    "env.force_limit=1000.0",
    "agent.eps_safe=0.99",
]
"""A few seconds of maze training through the graph: tiny networks and data, 10 decisions an episode (the
force limit and the reflex threshold are those of ``GraphProcesses.sim_and_controller``'s controller)."""


def stop(procs, timeout=45):
    """SIGINT (a clean shutdown), then SIGKILL after ``timeout``; the exit codes (None: killed). A node
    still running at ``timeout`` first gets SIGUSR1: its log ends with every thread's stack (the nodes'
    ``faulthandler``), which says where its shutdown hung."""
    for proc in procs:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGINT)
    codes = []
    for proc in procs:
        try:
            codes.append(proc.wait(timeout=timeout))
        except subprocess.TimeoutExpired:
            os.kill(proc.pid, signal.SIGUSR1)
            time.sleep(1.0)
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
            codes.append(None)
    return codes


class GraphProcesses:
    """The graph's processes on DDS domain ``domain``."""

    def __init__(self, domain: str) -> None:
        self.domain = domain

    def env(self) -> dict:
        env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=self.domain)
        env.pop("ROS_STATIC_PEERS", None)
        return env

    def start(self, args, log) -> subprocess.Popen:
        return subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT, env=self.env(), start_new_session=True)

    def sim_and_controller(self, logs):
        """The lockstep sim and a controller without reflex or violation (force limit 1 kN): the episodes of
        SMALL_MAZE_RUN run their 10 decisions, seconds of lockstep."""
        sim = self.start(SIM_ARGS, logs["sim"])
        controller = self.start(
            [
                str(BIN / "controller"),
                "--ros-args",
                "-p",
                "max_state_age:=0.0",
                "-p",
                "eps_safe:=0.99",
                "-p",
                "force_limit:=1000.0",
            ],
            logs["controller"],
        )
        return sim, controller
