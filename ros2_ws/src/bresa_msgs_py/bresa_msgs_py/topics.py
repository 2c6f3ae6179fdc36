"""Default topic names of the Bresa node graph (every node takes them as parameters ``topics.<key>``)."""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass
from typing import Any, Mapping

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
    """ActionCommand, agent -> controller."""
    reflex: str = REFLEX
    """ReflexEvent, controller -> agent."""
    action_result: str = ACTION_RESULT
    """ActionResult, controller -> agent."""
    critic: str = CRITIC
    """CriticUpdate, agent -> controller (latched)."""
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
    def declare(cls, node) -> "TopicNames":
        """Declare the ``topics.*`` parameters on an rclpy ``node`` (defaults as here) and read them back."""
        defaults = cls()
        node.declare_parameters("", list(defaults.parameters().items()))
        return cls.from_parameters(node.get_parameters_by_prefix(PARAMETER_PREFIX))
