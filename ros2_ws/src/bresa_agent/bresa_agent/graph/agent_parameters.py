"""The agent node's parameters as one table (name, default, description, read-only), which ``agent_node`` declares
with a ParameterDescriptor per row (``bresa_msgs_py.parameter_table``). Pure: no rclpy.

The agent node's parameters are these and its ``topics.*``; a run's configuration (task, env, agent, offline) is
plain YAML that ``bresa train`` reads (``config``), not parameters: the nodes' own settings that must match the
run are read from the sim's and the controller's parameter services instead (``node_specs.env_differences``).
"""

from __future__ import annotations

from bresa_agent.graph.graph_config import SIM
from bresa_msgs_py.parameter_table import ParameterSpec, parameter_table

SIM_RESET = "/sim/reset"

AGENT_PARAMETERS = parameter_table(
    ParameterSpec(
        "sim_node",
        SIM,
        "The node whose parameters hold the sim's env settings, checked against the run's at start-up; empty on "
        "the robot (no sim).",
    ),
    ParameterSpec(
        "reset_service",
        SIM_RESET,
        "The std_srvs/Trigger that puts the peg at the start before an episode (the controller's "
        "/bresa_controller/home homes the arm); empty: the operator does, and calls /bresa_agent/start.",
    ),
)
"""The agent node's parameters (its own; ``topics.*`` beside them: ``TopicNames``)."""
