"""The maze graph's settings: ``GraphConfig``, every field a launch argument (``key:=value``), read and
checked here; which node owns which parameter. Pure: no rclpy, no launch, no MuJoCo. ``node_specs.nodes``
turns a config into the graph's processes.
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass, field
from typing import Any, Iterable, Mapping

import yaml

from bresa_agent.yaml_values import as_numbers
from bresa_msgs_py.topics import TopicNames

MODES = ("lockstep", "realtime", "robot")
METHODS = ("bresa", "baseline")
"""= bresa_agent.config.METHODS (a test checks it), repeated so that this module imports without MuJoCo."""
TASK = "maze"

SIM, CONTROLLER, AGENT, RECORDER = "bresa_sim", "bresa_controller", "bresa_agent", "bresa_recorder"
GUARD = "bresa_torque_guard"
"""The node names (``-r __node:=<name>``); the torque guard runs on the robot only."""
ROLES = {"sim": SIM, "controller": CONTROLLER, "agent": AGENT, "guard": GUARD}
"""Prefix of an extra parameter in ``from_arguments`` (``sim.layout:=...``) -> the node it goes to."""
MANAGED = {
    SIM: ("mode", "seed", "use_sim_time"),
    CONTROLLER: ("reflex", "eps_safe", "critic_path", "dry_run"),
    AGENT: (),
    GUARD: ("input_topic",),
}
"""Parameters the graph sets from GraphConfig's fields; an extra parameter may not set them too."""
NODE_ENV_KEYS = {
    CONTROLLER: (
        "a_max",
        "stiffness_min",
        "stiffness_max",
        "kz",
        "kr",
        "force_limit",
        "speed",
        "tolerance",
        "action_time",
        "minor_action_size",
        "minor_action",
    ),
    SIM: ("ft_time_constant", "randomize_spheres", "layout", "push_force", "push_rate", "push_duration"),
}
"""The maze env's settings (``env.<key>`` of the run's config) that a node holds as its parameter of the
same name: the controller runs the trajectory and the reflex's a_hat, the sim the F/T filter, the
spheres and the random pushes. The graph passes them on from ``set:=env.<key>=...`` (training) or the run's config.yaml
(``run:=DIR``), and the agent checks them against its run (``env_differences``)."""
_PARAM_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*$")
_TRUE, _FALSE = ("true", "1", "yes", "on"), ("false", "0", "no", "off")
_NONE = ("", "none", "null", "~")


@dataclass(frozen=True)
class GraphConfig:
    """The maze graph's settings; every field is a launch argument (``key:=value``)."""

    mode: str = "lockstep"
    """"lockstep": the sim steps once the controller has answered (sim time); "realtime": wall clock;
    "robot": no sim node, the controller and the agent against the robot's driver (franka_ros2) in real
    time, with the parameters of ``franka.yaml`` and ``franka_agent.yaml`` (``node_specs.ROBOT_FILES``) under the
    graph's own (``node_specs.robot_parameters``)."""
    method: str | None = None
    """"bresa" (the controller's reflex on) or "baseline" (no reflex); None: "bresa" for a training, the
    run's method for a model test (``run``), which a method given here must then be."""
    episodes: int = 500
    """Episodes to train (Sec. IV-B.2b: 500), or to evaluate with ``run``."""
    seed: int = 0
    """The training seed, also the simulator's."""
    out: str = "runs/graph"
    """Run directory of the training."""
    critic_path: str = ""
    """A Q_risk checkpoint for the controller to start with ("": none until the agent sends one)."""
    eps_safe: float | None = None
    """Safety threshold of the reflex, for the controller and the agent; None: the task YAML's (training)
    or the run's (a model test, where another one is the test's threshold)."""
    dry_run: bool | None = None
    """The controller computes torques but does not publish them; None: not in the sim, as ``franka.yaml``
    says on the robot (true, until ``dry_run:=false``)."""
    run: str = ""
    """If set, the agent evaluates this run directory (``bresa evaluate``) instead of training."""
    sets: tuple[str, ...] = ()
    """``section.key=value`` overrides of the training config (``bresa train --set``)."""
    resume: bool = False
    """Continue the training in ``out`` (or the model test of ``run``) from its checkpoints (``--resume``):
    the same arguments as the run that stopped, plus ``resume:=true``."""
    topics: Mapping[str, str] = field(default_factory=dict)
    """Topic renames by TopicNames key (``topics.<key>``), given to every node alike."""
    sim_params: Mapping[str, Any] = field(default_factory=dict)
    """Extra parameters of the simulator (e.g. ``layout``, ``randomize_spheres``, ``perturbation_duration``)."""
    controller_params: Mapping[str, Any] = field(default_factory=dict)
    """Extra parameters of the controller."""
    agent_params: Mapping[str, Any] = field(default_factory=dict)
    """Extra parameters of the agent node."""
    guard_params: Mapping[str, Any] = field(default_factory=dict)
    """Extra parameters of the torque guard (``mode:=robot``: ``bresa_controller.torque_guard_node``)."""

    def __post_init__(self) -> None:
        _choice("mode", self.mode, MODES)
        if self.method is not None:
            _choice("method", self.method, METHODS)
        _integer("episodes", self.episodes, 1)
        _integer("seed", self.seed, 0)
        self._check_scalars()
        self._check_sets()
        self._check_nodes()

    def _check_scalars(self) -> None:
        for name in ("out", "critic_path", "run"):
            if not isinstance(getattr(self, name), str):
                raise ValueError(f"{name} must be a string, got {getattr(self, name)!r}")
        if not self.out:
            raise ValueError("out must be a run directory, got ''")
        if self.eps_safe is not None:
            if (
                isinstance(self.eps_safe, bool)
                or not isinstance(self.eps_safe, (int, float))
                or not 0.0 <= self.eps_safe <= 1.0
            ):
                raise ValueError(f"eps_safe must be a number in [0, 1] or None, got {self.eps_safe!r}")
            object.__setattr__(self, "eps_safe", float(self.eps_safe))
        if self.dry_run is not None and not isinstance(self.dry_run, bool):
            raise ValueError(f"dry_run must be true or false, got {self.dry_run!r}")
        if not isinstance(self.resume, bool):
            raise ValueError(f"resume must be true or false, got {self.resume!r}")

    def _check_sets(self) -> None:
        sets = (self.sets,) if isinstance(self.sets, str) else self.sets
        if not all(isinstance(s, str) and "=" in s.lstrip("=") for s in sets):
            raise ValueError(f"sets must be 'section.key=value' strings, got {self.sets!r}")
        object.__setattr__(self, "sets", tuple(sets))
        if self.run and self.sets:
            raise ValueError(
                "sets apply to training; an evaluated run keeps its own config "
                f"(run={self.run!r}; eps_safe:= tests it at another threshold)"
            )
        set_eps = self._eps_from_sets()
        if set_eps is not None and not 0.0 <= set_eps <= 1.0:
            raise ValueError(f"set agent.eps_safe must be a number in [0, 1], got {set_eps!r}")
        if set_eps is not None and self.eps_safe is not None and set_eps != self.eps_safe:
            raise ValueError(f"eps_safe={self.eps_safe} and set agent.eps_safe={set_eps} disagree")

    def _check_nodes(self) -> None:
        if not isinstance(self.topics, Mapping):
            raise ValueError(f"topics must be a mapping of TopicNames keys to names, got {self.topics!r}")
        TopicNames.from_parameters(dict(self.topics))  # unknown key or bad name: ValueError naming it
        object.__setattr__(self, "topics", dict(self.topics))
        if self.mode == "robot" and self.sim_params:
            raise ValueError(
                f"mode:=robot starts no sim node: sim.{next(iter(self.sim_params))} has none to go to "
                f"(the robot's driver takes its own parameters)"
            )
        if self.mode != "robot" and self.guard_params:
            raise ValueError(
                f"the torque guard runs on the robot only (mode:=robot): guard.{next(iter(self.guard_params))} "
                f"has no node to go to"
            )
        for role, node in ROLES.items():
            name = f"{role}_params"
            params = getattr(self, name)
            if not isinstance(params, Mapping):
                raise ValueError(f"{name} must be a mapping of parameter names to values, got {params!r}")
            object.__setattr__(
                self, name, {key: _check_param(f"{role}.{key}", key, value, node) for key, value in params.items()}
            )

    def _eps_from_sets(self) -> float | None:
        for item in reversed(self.sets):
            key, _, value = item.partition("=")
            if key.strip() == "agent.eps_safe":
                try:
                    return float(value)
                except ValueError:
                    raise ValueError(f"set agent.eps_safe must be a number, got {value!r}") from None
        return None

    @property
    def effective_eps_safe(self) -> float | None:
        """eps_safe, or the one in ``sets`` (``agent.eps_safe=...``), or None (the task YAML's)."""
        return self.eps_safe if self.eps_safe is not None else self._eps_from_sets()

    @classmethod
    def keys(cls) -> tuple[str, ...]:
        return tuple(f.name for f in dataclasses.fields(cls))

    @classmethod
    def from_arguments(cls, arguments: Iterable[str]) -> "GraphConfig":
        """A config from ``key:=value`` (or ``key=value``) strings, as ``ros2 launch`` takes them.

        Keys are the fields; besides, ``topics.<key>:=/name``, ``sim.<param>:=v``, ``controller.<param>:=v``
        and ``agent.<param>:=v`` (a YAML value) set one entry, and ``set:=section.key=value`` (repeatable)
        adds a training override. A later key wins. Raises ValueError naming an unknown key or a bad value.
        """
        values: dict[str, Any] = {}
        dicts: dict[str, dict[str, Any]] = {"topics": {}, **{f"{role}_params": {} for role in ROLES}}
        sets: list[str] = []
        for argument in arguments:
            if not isinstance(argument, str):
                raise ValueError(f"argument {argument!r} is not a 'key:=value' string")
            key, sep, value = argument.partition(":=")
            if not sep:
                key, sep, value = argument.partition("=")
            key = key.strip()
            if not sep or not key:
                raise ValueError(f"argument {argument!r} is not key:=value")
            prefix, dot, rest = key.partition(".")
            if dot and prefix == "topics":
                dicts["topics"][rest] = value
            elif dot and prefix in ROLES:
                dicts[f"{prefix}_params"][rest] = yaml_value(key, value)
            elif key == "set":
                sets.append(value)
            elif key in cls.keys():
                values[key] = _parse_field(key, value)
                if key in dicts:  # a whole mapping replaces the entries given so far
                    dicts[key] = dict(values.pop(key))
                elif key == "sets":
                    sets = list(values.pop(key))
            else:
                known = [*cls.keys(), "set", "topics.<key>", *(f"{role}.<param>" for role in ROLES)]
                raise ValueError(f"unknown graph argument {key!r}; known: {', '.join(known)}")
        return cls(**values, **dicts, sets=tuple(sets))


def _choice(name: str, value: Any, choices: tuple[str, ...]) -> None:
    if value not in choices:
        raise ValueError(f"unknown {name} {value!r}; one of: {', '.join(choices)}")


def _integer(name: str, value: Any, minimum: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")


def yaml_value(key: str, text: str) -> Any:
    """The YAML value of a launch argument's text ('' for blank); numbers in exponent form, in lists and
    mappings too, are floats (``yaml_values.as_numbers``: ``1e12``, which PyYAML reads as a string); ValueError
    naming ``key``."""
    try:
        return as_numbers(yaml.safe_load(text)) if text.strip() else ""
    except yaml.YAMLError as err:
        raise ValueError(f"{key}: {text!r} is not a YAML value ({err.problem})") from None


def _parse_field(key: str, text: str) -> Any:
    """The typed value of field ``key`` from its launch-argument string."""
    if key in ("episodes", "seed"):
        try:
            return int(text)
        except ValueError:
            raise ValueError(f"{key} must be an integer, got {text!r}") from None
    if key == "method":
        return None if text.strip().lower() in _NONE else text.strip()
    if key in ("eps_safe", "dry_run", "resume"):
        return _parse_scalar(key, text)
    if key == "sets":
        return _parse_sets(text)
    if key == "topics" or key.endswith("_params"):
        value = yaml_value(key, text)
        if value in ("", None):
            return {}
        if not isinstance(value, dict):
            raise ValueError(f"{key} must be a YAML mapping, got {text!r}")
        return value
    return text  # a string field


def _parse_scalar(key: str, text: str) -> Any:
    """eps_safe (a number or None), dry_run (a bool or None) or resume (a bool) from its string."""
    if key == "eps_safe":
        if text.strip().lower() in _NONE:
            return None
        try:
            return float(text)
        except ValueError:
            raise ValueError(f"eps_safe must be a number or empty, got {text!r}") from None
    if key in ("dry_run", "resume"):
        if key == "dry_run" and text.strip().lower() in _NONE:
            return None
        if text.strip().lower() in _TRUE:
            return True
        if text.strip().lower() in _FALSE:
            return False
        raise ValueError(f"{key} must be true or false, got {text!r}")


def _parse_sets(text: str) -> tuple:
    """The ``sets`` field: a YAML list of 'section.key=value' strings (or one string)."""
    value = yaml_value("sets", text)
    if value in ("", None):
        return ()
    if isinstance(value, str):
        return (value,)
    if not isinstance(value, list):
        raise ValueError(f"sets must be a YAML list of 'section.key=value' strings, got {text!r}")
    return tuple(value)


def _check_param(label: str, key: Any, value: Any, node: str) -> Any:
    """``value`` if it can be the ROS parameter ``key`` of ``node`` (a list of ints and floats: all floats;
    an int for one of the node's env settings, all doubles where numbers: a float)."""
    if not isinstance(key, str) or not _PARAM_NAME.match(key):
        raise ValueError(f"{label}: not a ROS parameter name")
    if key in MANAGED[node] or key.startswith("topics."):
        field_name = "topics.<key>" if key.startswith("topics.") else key
        raise ValueError(f"{label} is set by the graph; use {field_name}:=... instead")
    items = value if isinstance(value, list) else [value]
    if isinstance(value, list) and not value:
        raise ValueError(f"{label}: a ROS parameter cannot be an empty list")
    kinds = {bool if isinstance(v, bool) else int if isinstance(v, int) else type(v) for v in items}
    if not kinds <= {bool, int, float, str} or len(kinds) > 1 and kinds != {int, float}:
        raise ValueError(f"{label}: {value!r} is not a bool, int, float, string or a list of one of them")
    if any(isinstance(v, float) and not math.isfinite(v) for v in items):
        raise ValueError(f"{label}: {value!r} is not finite")
    if kinds == {int} and key in NODE_ENV_KEYS.get(node, ()):  # sim.push_force:=5 is the double 5.0
        return [float(v) for v in value] if isinstance(value, list) else float(value)
    return [float(v) for v in value] if kinds == {int, float} else value
