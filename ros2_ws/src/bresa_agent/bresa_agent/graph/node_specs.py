"""The maze node graph as data: which processes run, with which parameters and arguments.

``bresa launch maze`` (``launcher.py``, plain subprocesses) and ``launch/maze.launch.py`` (``ros2 launch``)
both build their processes from ``nodes(config)``, so the two start the same graph. Pure: no rclpy, no
launch. Three processes (four with a recording):

- ``bresa_sim`` (``ros2 run bresa_sim maze``): the MuJoCo maze; publishes /clock in lockstep.
- ``bresa_controller`` (``ros2 run bresa_controller controller``): impedance control and the reflex.
- ``bresa_agent`` (``ros2 run bresa_agent train`` or ``evaluate``, ``--transport ros``): the decision loop.
- ``bresa_torque_guard`` (``ros2 run bresa_controller torque_guard``, ``mode:=robot`` only, in place of the sim):
  forwards the controller's torques to franka_ros2's effort controller and zeroes them when they go stale.
- ``bresa_recorder`` (``ros2 run bresa_agent record``, with ``--record``): every topic into an MCAP file.

In lockstep the simulator publishes /clock (for tools: the recorder, rviz, ros2 bag) but the controller
and the agent keep wall time: each /clock message costs a node an executor callback in Python, which at
1 kHz slows the lockstep graph by a large share of its real-time rate (``bresa bench graph``). Neither needs
sim time: the agent's timeouts are wall time, and the controller's state-age check is off
(``max_state_age: 0``) because the sim steps only when the controller answers. ``controller.use_sim_time:=true
controller.max_state_age:=0.01`` (and ``agent.use_sim_time:=true``) put them back on sim time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import yaml

from bresa_agent.graph.graph_config import (
    AGENT,
    CONTROLLER,
    GUARD,
    MANAGED,
    METHODS,
    MODES,
    NODE_ENV_KEYS,
    RECORDER,
    ROLES,
    SIM,
    TASK,
    GraphConfig,
    yaml_value,
)
from bresa_agent.yaml_values import dotted

__all__ = [
    "AGENT",
    "CONTROLLER",
    "DEFAULT_LAYOUT",
    "GUARD",
    "MANAGED",
    "METHODS",
    "MODES",
    "NODE_ENV_KEYS",
    "RECORDER",
    "ROBOT_FILES",
    "ROLES",
    "SIM",
    "TASK",
    "GraphConfig",
    "NodeSpec",
    "env_differences",
    "layout_parameters",
    "nodes",
    "recorder",
    "robot_parameters",
    "ros_arguments",
    "yaml_literal",
]
"""The graph's names, its settings' (``graph_config``) among them, read as ``node_specs.X``."""
ROBOT_FILES = {"bresa_controller": "franka.yaml", "bresa_agent": "franka_agent.yaml"}
"""``mode:=robot``: no sim node; the controller's and the agent's parameters start from these shipped files."""


@dataclass(frozen=True)
class NodeSpec:
    """One process of the graph: ``ros2 run <package> <executable> <arguments> --ros-args -r __node:=<name>``
    with ``parameters`` (``-p key:=value`` each)."""

    package: str
    executable: str
    name: str
    parameters: dict[str, Any]
    arguments: list[str]


DEFAULT_LAYOUT = "maze_layout.yaml"
"""The sim's ``layout`` when none is given (= bresa_sim's; a test checks it)."""
HOME_CLEARANCE = 0.02
"""m: the homing's path above the walls' top."""


def env_differences(env: Mapping[str, Any], node_values: Mapping[str, Any]) -> dict[str, tuple[Any, Any]]:
    """``{key: (the node's value, the run's)}`` for the env settings where a node's parameter differs from
    the run's ``env`` (numbers to 1e-9 relative; a value the node does not report is skipped)."""

    def same(a: Any, b: Any) -> bool:
        if isinstance(a, (list, tuple)) or isinstance(b, (list, tuple)):
            return (
                isinstance(a, (list, tuple))
                and isinstance(b, (list, tuple))
                and len(a) == len(b)
                and all(same(x, y) for x, y in zip(a, b))
            )
        if isinstance(a, bool) or isinstance(b, bool):
            return a is b
        if isinstance(a, (int, float)) and isinstance(b, (int, float)):
            return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)
        return a == b

    return {
        key: (value, env.get(key))
        for key, value in node_values.items()
        if value is not None and key in env and not same(value, env[key])
    }


def _run_config(config: GraphConfig) -> dict[str, Any]:
    """``run``'s config.yaml as a mapping ({} when training, or when it is missing: the agent's evaluate
    then says so)."""
    path = Path(config.run) / "config.yaml" if config.run else None
    return dict(yaml.safe_load(path.read_text()) or {}) if path is not None and path.is_file() else {}


def _env_params(config: GraphConfig, run: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    """The env settings the sim and the controller take from the run: the ``env.`` entries of ``sets``
    (training), or the env of ``run``'s config.yaml (a model test of that run)."""
    env: dict[str, Any] = dict(run.get("env") or {})
    for assignment in config.sets:
        key, sep, value = assignment.partition("=")
        section, _, name = key.strip().partition(".")
        if sep and section == "env":
            env[name] = yaml_value(key.strip(), value)

    def param(value: Any) -> Any:  # every number among these settings is a float parameter of its node
        if isinstance(value, (list, tuple)):
            return [param(v) for v in value]
        return float(value) if isinstance(value, int) and not isinstance(value, bool) else value

    return {node: {key: param(env[key]) for key in keys if key in env} for node, keys in NODE_ENV_KEYS.items()}


def layout_parameters(layout: str) -> dict[str, Any]:
    """The controller's settings that follow the maze ``layout`` (a YAML path, or a file name in bresa_sim's
    config): the goal region (x, y, radius), the peg tip's height, where a homing ends (the start) and its
    height over the walls. ValueError for a layout that does not load."""
    from bresa_sim.maze.layout import MazeLayout  # the layout alone: no MuJoCo

    try:
        maze = MazeLayout.load(layout)
    except (OSError, ValueError) as exc:
        raise ValueError(f"sim.layout {layout!r}: {exc}") from None
    tip_z = maze.floor_z + maze.tip_height
    return {
        "goal": [float(maze.goal[0]), float(maze.goal[1]), maze.goal_radius],
        "tip_z": tip_z,
        "home_start": [float(maze.start[0]), float(maze.start[1]), tip_z],
        "home_clearance_z": maze.floor_z + maze.wall_height + HOME_CLEARANCE,
    }


def robot_parameters(package: str) -> dict[str, Any]:
    """The parameters of ``package``'s node in its ``ROBOT_FILES`` file, flat (``topics.wrench``)."""
    from bresa_msgs_py.share import config_file

    path = config_file(package, ROBOT_FILES[package])
    data = yaml.safe_load(path.read_text()) or {}
    params = data.get(f"/{package}", {}).get("ros__parameters")
    if not isinstance(params, dict):
        raise ValueError(f"{path}: no /{package}: ros__parameters mapping")
    return dotted(params)


def nodes(config: GraphConfig) -> list[NodeSpec]:
    """The processes of the graph: simulator (none with ``mode:=robot``), controller, agent (in start order).
    The sim's and the controller's env settings follow the run (``_env_params``) unless ``sim.<key>:=`` or
    ``controller.<key>:=`` names them; in the sim the controller's goal and homing follow the sim's layout
    (``layout_parameters``) unless ``controller.<key>:=`` names them. On the robot ``franka.yaml``'s come over a tested run's (a model test
    in the robot's settings, which it reports) and under a training's ``set:=env.<key>=...``, and a
    training on the robot trains in them (its ``--set``s). A model test's reflex follows the run's method
    (ValueError if ``method`` names another) and fires at the run's eps_safe unless ``eps_safe:=`` names
    another (the test's threshold, which the agent's evaluate reads from the controller and reports)."""
    lockstep, robot = config.mode == "lockstep", config.mode == "robot"
    topics = {f"topics.{key}": name for key, name in config.topics.items()}
    run = _run_config(config)
    method = run.get("method") or config.method or "bresa"  # a model test: the reflex is the run's method's
    if config.method is not None and method != config.method:
        raise ValueError(
            f"method:={config.method}, but {config.run} is a {method} run: its model test runs the "
            f"controller's reflex {'on' if method == 'bresa' else 'off'}; leave method out"
        )
    env = _env_params(config, run)
    sim = {"mode": config.mode, "seed": config.seed, "use_sim_time": False, **topics, **env[SIM], **config.sim_params}
    # on the robot the shipped files' settings, under the graph's own (the critic comes from critic_path:=
    # or from the agent, not from franka.yaml, whose critic_path is for a controller run by hand)
    on_robot = {
        role: robot_parameters(package) if robot else {}
        for role, package in (("controller", CONTROLLER), ("agent", AGENT))
    }
    franka = {k: v for k, v in on_robot["controller"].items() if not k.startswith("topics.") and k != "critic_path"}
    # the driver's topics (franka.yaml's: /franka/joint_states, the broadcaster's wrench, the guard's input) are
    # the controller's alone; a topics.<key>:= given to the graph still wins
    driver_topics = {k: v for k, v in on_robot["controller"].items() if k.startswith("topics.")}
    dry_run = config.dry_run if config.dry_run is not None else bool(franka.get("dry_run", False))
    tested, trained = (env[CONTROLLER], {}) if config.run else ({}, env[CONTROLLER])
    # in the sim the goal and the homing follow the sim's maze (on the robot: franka.yaml, the real maze's)
    maze = {} if robot else layout_parameters(sim.get("layout", DEFAULT_LAYOUT))
    controller = {
        "use_sim_time": False,
        **maze,
        **tested,
        **franka,
        **trained,
        "reflex": method == "bresa",
        "critic_path": config.critic_path,
        "dry_run": dry_run,
        **({"max_state_age": 0.0} if lockstep else {}),
        **driver_topics,
        **topics,
        **config.controller_params,
    }
    if config.effective_eps_safe is not None:
        controller["eps_safe"] = config.effective_eps_safe
    elif (run.get("agent") or {}).get("eps_safe") is not None:  # a model test: the reflex at the run's threshold
        controller["eps_safe"] = float(run["agent"]["eps_safe"])
    agent = {"use_sim_time": False, **on_robot["agent"], **topics, **config.agent_params}
    if config.run:
        executable = "evaluate"
        arguments = ["--transport", "ros", "--run", config.run, "--episodes", str(config.episodes)]
        arguments += ["--resume"] if config.resume else []
    else:
        executable = "train"
        arguments = [
            "--transport",
            "ros",
            "--task",
            TASK,
            "--method",
            method,
            "--seeds",
            str(config.seed),
            "--episodes",
            str(config.episodes),
            "--out",
            config.out,
        ]
        sets = list(config.sets)
        if config.eps_safe is not None and config._eps_from_sets() is None:
            sets.append(f"agent.eps_safe={config.eps_safe!r}")
        # on the robot, the run's env is the robot's: the controller's env settings (franka.yaml's, or
        # controller.<key>:=) as the run's, unless a set:= gave them
        sets += [
            f"env.{key}={yaml_literal(controller[key])}"
            for key in NODE_ENV_KEYS[CONTROLLER]
            if robot and key in controller and key not in trained
        ]
        arguments += [a for s in sets for a in ("--set", s)]
        arguments += ["--resume"] if config.resume else []
    # on the robot, the torque guard between the controller and the effort controller (its input: the
    # controller's output topic)
    guard = {
        "use_sim_time": False,
        **config.guard_params,
        "input_topic": controller.get("topics.effort_commands", "/joint_group_effort_controller/commands"),
    }
    return [
        *(
            [NodeSpec("bresa_controller", "torque_guard", GUARD, guard, [])]
            if robot
            else [NodeSpec("bresa_sim", "maze", SIM, sim, [])]
        ),
        NodeSpec("bresa_controller", "controller", CONTROLLER, controller, []),
        NodeSpec("bresa_agent", executable, AGENT, agent, arguments),
    ]


def recorder(config: GraphConfig, path: str) -> NodeSpec:
    """The fourth process of ``--record FILE.mcap``: every topic of the graph into ``path``."""
    topics = {f"topics.{key}": name for key, name in config.topics.items()}
    return NodeSpec("bresa_agent", "record", RECORDER, {"use_sim_time": False, **topics}, ["--out", path])


def yaml_literal(value: Any) -> str:
    """``value`` as the YAML text that ``-p key:=<text>`` reads back as the same typed parameter."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            return ".nan" if math.isnan(value) else ".inf" if value > 0 else "-.inf"
        text = repr(value)
        return text if "." in text or "e" in text else text + ".0"  # a double, never an integer
    if isinstance(value, str):  # quoted: "1e-05", "true", "inf" or "" stay strings
        return "'" + value.replace("'", "''") + "'"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(yaml_literal(v) for v in value) + "]"
    raise TypeError(f"no ROS parameter literal for {value!r}")


def ros_arguments(spec: NodeSpec) -> list[str]:
    """``--ros-args -r __node:=<name> -p key:=value ...``: what ``ros2 launch`` passes a Node."""
    args = ["--ros-args", "-r", f"__node:={spec.name}"]
    for key, value in spec.parameters.items():
        args += ["-p", f"{key}:={yaml_literal(value)}"]
    return args
