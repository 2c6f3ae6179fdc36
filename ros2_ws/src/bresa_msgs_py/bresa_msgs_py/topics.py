"""Default topic names of the Bresa node graph (every node takes them as parameters ``topics.<key>``)."""

from __future__ import annotations

import dataclasses
import importlib
import re
from dataclasses import dataclass
from typing import Any, Mapping

from bresa_msgs_py.parameter_table import ParameterSpec, parameter_table

JOINT_STATES = "/joint_states"
WRENCH = "/ft_sensor/wrench"
EFFORT_COMMANDS = "/joint_group_effort_controller/commands"
ACTION = "/bresa/action"
REFLEX = "/bresa/reflex"
ACTION_RESULT = "/bresa/action_result"
CRITIC = "/bresa/critic"
CLOCK = "/clock"

PARAMETER_PREFIX = "topics"
_TOPIC_NAME = re.compile(r"^(~/|/)?[A-Za-z_][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*$")
"""A ROS 2 topic name: absolute, relative or private (``~/``), tokens of alphanumerics and ``_``."""


TOPIC_TYPES = {
    "joint_states": "sensor_msgs/msg/JointState",
    "wrench": "geometry_msgs/msg/WrenchStamped",
    "effort_commands": "std_msgs/msg/Float64MultiArray",
    "action": "bresa_interfaces/msg/ActionCommand",
    "reflex": "bresa_interfaces/msg/ReflexEvent",
    "action_result": "bresa_interfaces/msg/ActionResult",
    "critic": "bresa_interfaces/msg/CriticUpdate",
    "clock": "rosgraph_msgs/msg/Clock",
}
"""The message type of every topic, by key (``bresa_msgs_py.robot`` and ``.events`` convert them)."""


def message_type(key: str):
    """The message class of topic ``key`` (imported now: the ROS message packages are needed here)."""
    package, kind, name = TOPIC_TYPES[key].split("/")
    return getattr(importlib.import_module(f"{package}.{kind}"), name)


TOPIC_DESCRIPTIONS = {
    "joint_states": "arm's joint states, sim or driver -> controller",
    "wrench": "F/T sensor's wrench, sensor -> controller",
    "effort_commands": "joint torque commands, controller -> effort controller or sim",
    "action": "actions, agent -> controller",
    "reflex": "reflex events, controller -> agent",
    "action_result": "action results, controller -> agent",
    "critic": "safety critic's updates (latched), agent -> controller",
    "clock": "simulated time, sim -> all (use_sim_time)",
}
"""What each topic carries, as its ``topics.<key>`` parameter describes it."""


@dataclass(frozen=True)
class TopicNames:
    """Every topic of the graph, by key; a node reads each from its parameter ``topics.<key>``."""

    joint_states: str = JOINT_STATES
    """sensor_msgs/JointState, sim or driver -> controller."""
    wrench: str = WRENCH
    """geometry_msgs/WrenchStamped, F/T sensor -> controller."""
    effort_commands: str = EFFORT_COMMANDS
    """std_msgs/Float64MultiArray, controller -> JointGroupEffortController or sim."""
    action: str = ACTION
    """bresa_interfaces/ActionCommand, agent -> controller."""
    reflex: str = REFLEX
    """bresa_interfaces/ReflexEvent, controller -> agent."""
    action_result: str = ACTION_RESULT
    """bresa_interfaces/ActionResult, controller -> agent."""
    critic: str = CRITIC
    """bresa_interfaces/CriticUpdate, agent -> controller (latched)."""
    clock: str = CLOCK
    """rosgraph_msgs/Clock, sim -> all (use_sim_time)."""

    def __post_init__(self) -> None:
        for key, name in dataclasses.asdict(self).items():
            if not isinstance(name, str) or not _TOPIC_NAME.match(name):
                raise ValueError(f"topic {PARAMETER_PREFIX}.{key} is not a valid ROS topic name: {name!r}")

    @classmethod
    def keys(cls) -> tuple[str, ...]:
        return tuple(f.name for f in dataclasses.fields(cls))

    @classmethod
    def from_parameters(cls, params: Mapping[str, Any]) -> "TopicNames":
        """The defaults overridden by ``params``, keyed ``<key>`` or ``topics.<key>``; values are str or
        rclpy Parameters. Raises ValueError naming an unknown key."""
        overrides = {}
        for key, value in params.items():
            name = key[len(PARAMETER_PREFIX) + 1 :] if key.startswith(PARAMETER_PREFIX + ".") else key
            if name not in cls.keys():
                raise ValueError(f"unknown topic parameter {key!r}; known: {list(cls.keys())}")
            overrides[name] = getattr(value, "value", value)
        return cls(**overrides)

    def parameters(self) -> dict[str, str]:
        """``{"topics.<key>": name}``, to declare or to write in a ``ros__parameters`` YAML."""
        return {f"{PARAMETER_PREFIX}.{key}": name for key, name in dataclasses.asdict(self).items()}

    @classmethod
    def parameter_table(cls) -> dict[str, ParameterSpec]:
        """The ``topics.*`` rows of a node's parameter table (defaults as here)."""
        return parameter_table(
            *(
                ParameterSpec(
                    name,
                    default,
                    f"The topic of the {TOPIC_DESCRIPTIONS[name.split('.', 1)[1]]}.",
                    constraints="a ROS topic name (absolute, relative or ~/private)",
                )
                for name, default in cls().parameters().items()
            )
        )

    @classmethod
    def declare(cls, node) -> "TopicNames":
        """Declare the ``topics.*`` parameters on an rclpy ``node`` (defaults as here, each with its
        ParameterDescriptor) and read them back."""
        from bresa_msgs_py.parameters import declare_table  # (rclpy: only where a node is)

        return cls.from_parameters(declare_table(node, cls.parameter_table()))
