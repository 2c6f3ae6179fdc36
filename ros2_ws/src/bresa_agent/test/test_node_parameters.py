"""The graph's nodes' parameters as ``ros2 param describe`` reads them: through each node's parameter services
(``list_parameters``, ``describe_parameters``, ``set_parameters``, with rclpy's AsyncParameterClient), over Fast
DDS on this module's domain (loopback only). The sim, the controller and the torque guard run as their
executables; the agent node as ``train --transport ros`` makes it (``GraphSession``), in this process. Every
parameter has a description and is read-only, each table row's range is in its descriptor, and a set at run time
is refused, the value unchanged."""

import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ros_domains import ros_domain

DOMAIN_ID = ros_domain(28)
BIN = Path(sys.executable).parent
RCLPY_OWN = {"use_sim_time", "start_type_description_service"}
"""The parameters rclpy declares on every node."""


def _env() -> dict:
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=DOMAIN_ID, PYTHONUNBUFFERED="1")
    env.pop("ROS_STATIC_PEERS", None)
    return env


def _tables():
    from bresa_agent.graph.agent_parameters import AGENT_PARAMETERS
    from bresa_controller.controller_parameters import CONTROLLER_PARAMETERS
    from bresa_controller.torque_guard import GUARD_PARAMETERS
    from bresa_msgs_py.topics import TopicNames
    from bresa_sim.sim_parameters import SIM_PARAMETERS

    topics = TopicNames.parameter_table()
    return {
        "bresa_controller": {**CONTROLLER_PARAMETERS, **topics},
        "bresa_sim": {**SIM_PARAMETERS, **topics},
        "bresa_torque_guard": dict(GUARD_PARAMETERS),
        "bresa_agent": {**AGENT_PARAMETERS, **topics},
    }


EXECUTABLES = {
    "bresa_controller": ["controller"],
    "bresa_sim": ["maze", "--ros-args", "-p", "mode:=lockstep"],  # (lockstep: no 1 kHz spin without a controller)
    "bresa_torque_guard": ["torque_guard"],
}
SETS = {
    "bresa_controller": ("eps_safe", 0.3),
    "bresa_sim": ("push_force", 5.0),
    "bresa_torque_guard": ("deadline", 0.01),
    "bresa_agent": ("reset_service", ""),
}
"""A value in range for one parameter of each node: a set of it at run time is refused all the same."""


@pytest.fixture(scope="module")
def graph(tmp_path_factory):
    """The three executables, the agent's GraphSession and a client node of the test's (after ``rclpy.init``)."""
    os.environ.update(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=DOMAIN_ID)
    logs = tmp_path_factory.mktemp("logs")
    procs = {}
    for name, args in EXECUTABLES.items():
        with open(logs / f"{name}.log", "w") as log:
            procs[name] = subprocess.Popen(
                [str(BIN / args[0]), *args[1:]], stdout=log, stderr=subprocess.STDOUT, env=_env()
            )
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from bresa_agent.graph.agent_node import GraphSession
    from bresa_sim.maze import MazeConfig

    session = GraphSession(MazeConfig())  # (rclpy.init: this process's context)
    client = rclpy.create_node("parameter_probe")
    executor = SingleThreadedExecutor()
    executor.add_node(client)
    try:
        yield client, executor, procs, logs
    finally:
        executor.shutdown()
        client.destroy_node()
        session.close()
        for proc in procs.values():
            proc.send_signal(signal.SIGINT)
        for proc in procs.values():
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


def _call(executor, future, timeout=30.0):
    deadline = time.monotonic() + timeout
    while not future.done() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    assert future.done(), "no answer from the parameter service"
    return future.result()


def _client(graph, node: str):
    from rclpy.parameter_client import AsyncParameterClient

    client_node, executor, procs, logs = graph
    params = AsyncParameterClient(client_node, node)
    deadline = time.monotonic() + 120.0  # (the controller loads Pinocchio and torch and compiles its kernels)
    while not params.services_are_ready() and time.monotonic() < deadline:
        proc = procs.get(node)
        if proc is not None and proc.poll() is not None:
            pytest.fail(f"{node} exited {proc.returncode}: {(logs / f'{node}.log').read_text()}")
        executor.spin_once(timeout_sec=0.1)
    assert params.services_are_ready(), f"{node}'s parameter services did not come up"
    return params, executor


@pytest.mark.parametrize("node", ["bresa_controller", "bresa_sim", "bresa_torque_guard", "bresa_agent"])
def test_every_parameter_is_described_with_its_tables_range_and_read_only(graph, node):
    from rcl_interfaces.msg import ParameterType

    from bresa_msgs_py.parameters import descriptor

    table = _tables()[node]
    params, executor = _client(graph, node)
    names = sorted(_call(executor, params.list_parameters()).result.names)
    assert set(names) == set(table) | RCLPY_OWN  # every row declared, nothing outside the table but rclpy's own
    described = {d.name: d for d in _call(executor, params.describe_parameters(names)).descriptors}
    assert set(described) == set(names)
    for name, d in described.items():
        assert d.description.strip(), f"{node}: {name} has no description"
        assert d.read_only, f"{node}: {name} is not read-only"
        assert not d.dynamic_typing and d.type != ParameterType.PARAMETER_NOT_SET, name
    for name, row in table.items():
        d, want = described[name], descriptor(row)
        assert d.description == row.description and d.additional_constraints == want.additional_constraints, name
        got_ranges = [(r.from_value, r.to_value) for r in (*d.floating_point_range, *d.integer_range)]
        want_ranges = [(r.from_value, r.to_value) for r in (*want.floating_point_range, *want.integer_range)]
        assert got_ranges == want_ranges, name
        if row.low is not None and not row.low_open:  # a closed lower end: the descriptor's, as the check's
            assert got_ranges[0][0] == row.low and (row.high is None or got_ranges[0][1] == row.high), name
            assert row.high is not None or math.isinf(got_ranges[0][1]) or got_ranges[0][1] == 2**63 - 1, name


@pytest.mark.parametrize("node", ["bresa_controller", "bresa_sim", "bresa_torque_guard", "bresa_agent"])
def test_a_set_at_run_time_is_refused_and_changes_nothing(graph, node):
    from rclpy.parameter import Parameter

    name, value = SETS[node]
    params, executor = _client(graph, node)
    before = _call(executor, params.get_parameters([name])).values[0]
    for param in (Parameter(name, value=value), Parameter("use_sim_time", value=True)):
        (result,) = _call(executor, params.set_parameters([param])).results
        assert not result.successful and "read-only" in result.reason, result.reason
    after = _call(executor, params.get_parameters([name, "use_sim_time"])).values
    assert after[0] == before and after[1].bool_value is False
