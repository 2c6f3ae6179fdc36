"""The sim node's parameters as one table (name, default, description, range, read-only): the node declares
each row with its ParameterDescriptor and checks the value given against it (``bresa_msgs_py.parameter_table``);
the rules across values (a profile that holds its last command takes no ``command_timeout``) stay in the node.
Pure: no rclpy.
"""

from __future__ import annotations

from bresa_msgs_py.parameter_table import ParameterSpec, parameter_table
from bresa_msgs_py.realtime import thread_priority_spec
from bresa_sim.driver_profiles import PROFILES
from bresa_sim.maze.physics import FT_TIME_CONSTANT, Pushes

MODES = ("realtime", "lockstep")
_PUSHES = Pushes()
COMMAND_TIMEOUT = 0.1
"""``command_timeout``'s default where the driver does not hold its last command (``bresa`` profile)."""

SIM_PARAMETERS = parameter_table(
    ParameterSpec(
        "mode",
        "realtime",
        "realtime: 1 kHz ticks paced on the wall clock, zero torque once commands stop for command_timeout; "
        "lockstep: a tick per command, as fast as the graph runs, the time on /clock.",
        choices=MODES,
    ),
    ParameterSpec(
        "layout",
        "maze_layout.yaml",
        "The maze layout: a YAML path, or a file name in bresa_sim's config folder.",
        constraints="a maze layout file",
    ),
    ParameterSpec("seed", 0, "Seed of the sphere positions drawn at each reset.", low=0),
    ParameterSpec("randomize_spheres", True, "Draw new sphere positions at each reset (false: the layout's)."),
    ParameterSpec(
        "perturbation_duration",
        0.2,
        "How long (s) a WrenchStamped on /sim/perturbation pushes the peg.",
        low=0.0,
        low_open=True,
        unit="s",
    ),
    ParameterSpec(
        "push_force",
        _PUSHES.force,
        "Random pushes on the peg (N), like the paper's real-world stick, as the training env's env.push_force; "
        "0: none.",
        low=0.0,
        unit="N",
    ),
    ParameterSpec(
        "push_rate",
        _PUSHES.rate,
        "Mean random pushes per second of simulated time (Poisson arrivals).",
        low=0.0,
        low_open=True,
        unit="1/s",
    ),
    ParameterSpec(
        "push_duration", _PUSHES.duration, "How long (s) each random push lasts.", low=0.0, low_open=True, unit="s"
    ),
    ParameterSpec(
        "profile",
        "bresa",
        "The driver's interface the sim presents: bresa (its own topics), or franka_ros2 (an FR3 under "
        "franka_ros2: its topics, rates, QoS, frames and joint names; bresa_sim.driver_profiles).",
        choices=tuple(PROFILES),
    ),
    ParameterSpec(
        "command_timeout",
        COMMAND_TIMEOUT,
        "Real-time mode: zero torque once no command has come for this long (s), as libfranka stops the arm; "
        "0: no check. Default 0.1, and 0 with profile franka_ros2 (its effort controller holds the last command).",
        low=0.0,
        unit="s",
        constraints="0 with profile franka_ros2",
    ),
    ParameterSpec(
        "stats_path",
        "",
        "Where the tick periods and latencies go at exit, as JSON (bresa bench graph); empty: nowhere.",
        constraints="a file in an existing directory",
    ),
    thread_priority_spec("the sim loop's thread"),
    ParameterSpec(
        "ft_time_constant",
        FT_TIME_CONSTANT,
        "Time constant (s) of the F/T reading's first-order low-pass, as a real sensor's; 0: the raw reading.",
        low=0.0,
        unit="s",
    ),
)
"""The sim node's parameters (its own; ``topics.*`` beside them: ``TopicNames``)."""
