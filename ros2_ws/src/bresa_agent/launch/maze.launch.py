"""``ros2 launch bresa_agent maze.launch.py [key:=value ...]``: the maze graph (simulator, controller, agent).

The graph is ``bresa_agent.graph.node_specs.nodes(GraphConfig)``, the same that ``bresa launch maze`` starts: one
launch argument per GraphConfig field (plus ``set``, one ``--set`` override of the training, and the dotted
``topics.<key>:=``, ``sim.<param>:=``, ``controller.<param>:=``, ``agent.<param>:=`` ones), resolved
into a GraphConfig by an OpaqueFunction, then one ``launch_ros.actions.Node`` per NodeSpec.
``launch`` and ``launch_ros`` are imported inside ``generate_launch_description`` so that this file
imports (and ``NODE_NAMES`` is read) where ROS 2's launch is not installed.
"""

import dataclasses

from bresa_agent.graph import node_specs
from bresa_agent.graph.node_specs import GraphConfig

_DEFAULTS = GraphConfig()
NODES = tuple((spec.package, spec.executable, spec.name) for spec in node_specs.nodes(_DEFAULTS))
"""(package, executable, node name) of every process, with the default arguments."""
NODE_NAMES = tuple(name for _, _, name in NODES)


def _default_text(name: str) -> str:
    """The launch-argument default of field ``name``: text that GraphConfig.from_arguments reads back."""
    value = getattr(_DEFAULTS, name)
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (dict, tuple)):
        return "{}" if isinstance(value, dict) else "[]"
    return str(value)


def _field_help(name: str) -> str:
    return {
        "mode": "lockstep | realtime | robot (no sim: franka.yaml, franka_agent.yaml)",
        "method": "bresa | baseline ('' = bresa, or the run's own with run)",
        "eps_safe": "safety threshold ('' = the task YAML's)",
        "run": "evaluate this run instead of training",
        "sets": "YAML list of section.key=value training overrides",
        "topics": "YAML mapping of TopicNames keys to topic names",
    }.get(name, name.replace("_", " "))


def dotted_arguments(configurations) -> list[str]:
    """Every dotted argument given (``topics.<key>``, ``sim.<param>``, ``controller.<param>``, ``agent.<param>``:
    ``ros2 launch`` keeps undeclared ``name:=value`` arguments among the launch configurations, and these
    cannot be declared, having no fixed names), as ``GraphConfig.from_arguments`` takes them: it refuses a
    misspelt prefix (``controler.tip_z``), which would otherwise be dropped without a word."""
    return [f"{key}:={value}" for key, value in configurations.items() if "." in key]


def _nodes(context, *args, **kwargs):
    from launch.substitutions import LaunchConfiguration
    from launch_ros.actions import Node

    arguments = [f"{f.name}:={LaunchConfiguration(f.name).perform(context)}" for f in dataclasses.fields(GraphConfig)]
    one_set = LaunchConfiguration("set").perform(context)
    if one_set:
        arguments.append(f"set:={one_set}")
    arguments += dotted_arguments(context.launch_configurations)
    config = GraphConfig.from_arguments(arguments)  # ValueError naming the bad argument
    return [
        Node(
            package=spec.package,
            executable=spec.executable,
            name=spec.name,
            parameters=[spec.parameters],
            arguments=spec.arguments,
            output="screen",
            emulate_tty=True,
        )
        for spec in node_specs.nodes(config)
    ]


def generate_launch_description():
    from launch import LaunchDescription
    from launch.actions import DeclareLaunchArgument, OpaqueFunction

    declared = [
        DeclareLaunchArgument(f.name, default_value=_default_text(f.name), description=_field_help(f.name))
        for f in dataclasses.fields(GraphConfig)
    ]
    declared.append(DeclareLaunchArgument("set", default_value="", description="one section.key=value override"))
    return LaunchDescription([*declared, OpaqueFunction(function=_nodes)])
