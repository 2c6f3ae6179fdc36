"""The controller node's parameters: one table (``CONTROLLER_PARAMETERS``: name, default, description, range,
read-only) that the node declares with a ParameterDescriptor per row and checks each value against, read once
into a frozen record (``controller_parameters``, with the checks across values), so that a bad value stops the
node at start-up with the reason (exit 2).

The defaults are the sim's (``config/controller.yaml`` sets the same); ``config/franka.yaml`` overrides
what differs on the robot (``dry_run``, ``max_wrench_age``, ``home_tare``, the real-time priority).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, fields, is_dataclass
from typing import Any, Mapping

import numpy as np

from bresa_controller.ft_tare import WrenchTare
from bresa_controller.homing import HomingConfig
from bresa_core.impedance import ImpedanceConfig
from bresa_core.trajectory_controller import MINOR_ACTIONS, TrajectoryConfig
from bresa_msgs_py.events import ActionLimits
from bresa_msgs_py.parameter_table import ParameterSpec, parameter_table
from bresa_msgs_py.realtime import check_priority, thread_priority_spec
from bresa_msgs_py.robot import PANDA_JOINTS
from bresa_msgs_py.stats import check_stats_path

TRAINED_SPEED, TRAINED_ACTION_TIME, TRAINED_MINOR_ACTION = 0.05, 1.5, "from_tip"
"""The trajectory the maze is trained with by default (bresa_agent's maze.yaml; the paper's values are
``bresa study maze_paper``'s): the node's defaults, so that a model trained with the defaults runs as it was
trained, and the agent's start-up check (``env_differences``) passes."""


@dataclass(frozen=True)
class ControllerParameters:
    eps_safe: float
    """The reflex's threshold on Q_risk (Algorithm 1)."""
    reflex: bool
    """Bresa: Q_risk on every minor action; False: the baseline's controller, no reflex."""
    dry_run: bool
    """Publish the torques on a side topic and command zero."""
    max_state_age: float
    """A joint state older than this (s) gets zero torque (0: no check, as in lockstep)."""
    joint_names: tuple[str, ...]
    """The arm's 7 joints in the joint states, in the model's order: the driver's names (franka_ros2 names
    them after its ``arm_id``: ``fr3_joint1``... for an FR3; the sim and the Panda: ``panda_joint1``...)."""
    max_state_gap: float
    """Joint states whose stamps break off for longer than this (s), or run backwards: the sim or driver
    restarted; the controller ends its actions and re-holds (``bresa_controller.state_gap``; 0: no check)."""
    max_wrench_age: float
    """No F/T wrench for this long of joint states (s): the reading is lost (0: no check). Off by default:
    the sim publishes the wrench with each joint state, so a sim that dies stops both, and a wrench sample
    dropped by DDS on a loaded machine is no lost sensor; franka.yaml sets 0.05 s."""
    force_limit: float
    """The constraint: contact force magnitude over this (N)."""
    limits: ActionLimits
    trajectory: TrajectoryConfig
    action_time: float
    """An action's time limit (s): the target may be behind a wall."""
    tip_z: float
    goal: tuple[float, float, float] | None
    """(x, y, radius) of the goal region, or None (radius 0: no goal check)."""
    nullspace_stiffness: float
    homing: HomingConfig
    home_tare: bool
    """Tare the F/T sensor at the start after each homing (a real sensor; the sim's reads tared)."""
    tare_samples: int
    tare_max_spread: float
    stats_path: str
    """Where the tick times go at exit (``bresa bench graph``); empty: nowhere."""
    thread_priority: int
    """SCHED_FIFO priority of the ticks' thread (0: the default scheduler; ``bresa_msgs_py.realtime``)."""
    critic_path: str
    """A TorchScript critic to load at start-up (empty: wait for ``/bresa/critic``)."""
    world_frames: tuple[str, ...]
    """The wrench frame_ids whose readings are in world axes (the robot's base is the world's origin, as in the
    sim); a reading in any other frame is the sensor's, rotated into the world by the tip's orientation."""
    wrench_best_effort: bool
    """Subscribe to the F/T topic best-effort: for a sensor's driver that publishes so (ROS 2's sensor-data
    QoS), which a reliable subscription never matches (``bresa_msgs_py.qos``)."""
    critic_wait: float
    """Bresa: an action that comes before the first critic waits this long (s) for it, then is rejected
    (the critic and the actions arrive on different threads, in no fixed order)."""
    robot_description: str = ""
    """The URDF of the arm driven, as XML text (ros2_control's ``robot_description``); "" with ``urdf_path`` "":
    the shipped Panda + peg (``bresa_core.robot_model``), onto whose joints ``joint_names`` map in order.
    A given URDF's joints must be ``joint_names`` (others, such as fingers, are locked)."""
    urdf_path: str = ""
    """The same URDF from a file (one of the two, or neither)."""
    tip_frame: str = "peg_tip"
    """The URDF frame of the end effector x of the impedance law (Eq. 2): the peg's end."""
    ft_frame: str = "peg"
    """The URDF frame a sensor-frame wrench is expressed in (rigidly on the tip's link): the F/T sensor's."""

    @property
    def max_ticks(self) -> int:
        """An action's time limit in ticks."""
        return int(round(self.action_time / self.trajectory.dt))

    @property
    def max_wrench_ticks(self) -> int:
        """``max_wrench_age`` in joint states (``bresa_controller.ft_watch``)."""
        return int(round(self.max_wrench_age / self.trajectory.dt))

    def impedance(self, posture) -> ImpedanceConfig:
        """The impedance law's settings, with ``posture`` (7,) as the nullspace target and this control
        period (the torque rate limit per tick is ``torque_rate_limit * dt``)."""
        t = self.trajectory
        return ImpedanceConfig(
            Kz=t.kz, Kr=t.kr, dt=t.dt, posture=tuple(posture), nullspace_stiffness=self.nullspace_stiffness
        )


_TRAJECTORY = dataclasses.replace(TrajectoryConfig(), speed=TRAINED_SPEED, minor_action=TRAINED_MINOR_ACTION)
"""The trajectory's defaults: the training defaults (bresa_agent's maze.yaml), which the agent checks."""
_HOMING = HomingConfig()


def _positive(name: str, default: float, unit: str, description: str, **kw) -> ParameterSpec:
    return ParameterSpec(name, default, description, low=0.0, low_open=True, unit=unit, **kw)


def _age(name: str, default: float, description: str) -> ParameterSpec:
    return ParameterSpec(name, default, description, low=0.0, unit="s")


CONTROLLER_PARAMETERS = parameter_table(
    ParameterSpec("eps_safe", 0.45, "The reflex's threshold on Q_risk (Algorithm 1, Sec. IV-B.2b).", low=0.0, high=1.0),
    ParameterSpec("reflex", True, "Bresa: Q_risk on every minor action (tick); false: the baseline's controller."),
    ParameterSpec("dry_run", False, "Publish the torques on /bresa/controller/effort_dry_run and command zero."),
    _age(
        "max_state_age",
        0.01,
        "A joint state older than this (s) gets zero task torque (the driver's gravity compensation holds the "
        "arm); 0: no check, as in lockstep.",
    ),
    _age(
        "max_state_gap",
        0.5,
        "Joint states whose stamps break off for longer than this (s), or run backwards: the sim or driver "
        "restarted; the controller ends its actions and re-holds. 0: no check.",
    ),
    ParameterSpec(
        "joint_names",
        list(PANDA_JOINTS),
        "The arm's 7 joints in the joint states, in the model's order: the driver's names (franka_ros2: "
        "fr3_joint1..7 for an FR3; the sim and the Panda: panda_joint1..7).",
        constraints="7 different names",
    ),
    _age(
        "max_wrench_age",
        0.0,
        "No F/T wrench for this long of joint states (s): the reading is lost, the action ends and actions are "
        "rejected until wrenches come again. 0: no check (the sim publishes both together; franka.yaml: 0.05).",
    ),
    _positive("force_limit", 30.0, "N", "The constraint c: contact force magnitude over this (N, Sec. IV-B.2)."),
    _positive("a_max", 0.03, "m", "The largest |dp_x|, |dp_y| of an action (m); a larger one is rejected."),
    _positive("stiffness_min", 300.0, "N/m", "The least K1, K2 of an action (N/m).", constraints="<= stiffness_max"),
    _positive("stiffness_max", 1000.0, "N/m", "The largest K1, K2 of an action (N/m).", constraints=">= stiffness_min"),
    _positive("speed", _TRAJECTORY.speed, "m/s", "Speed of an action's linear reference (m/s)."),
    _positive("tolerance", _TRAJECTORY.tolerance, "m", "An action ends when the tip is within this of its target (m)."),
    _positive(
        "minor_action_size",
        _TRAJECTORY.minor_action_size,
        "m",
        "Path length of the reference segment that forms a minor action a_hat (m).",
    ),
    ParameterSpec(
        "minor_action",
        _TRAJECTORY.minor_action,
        "What a_hat's dx, dy is: from_tip, from the tip to the reference minor_action_size ahead (the training "
        "default); reference, the reference's own displacement (the paper's).",
        choices=MINOR_ACTIONS,
    ),
    _positive("kz", _TRAJECTORY.kz, "N/m", "Fixed translational stiffness along z (N/m, Sec. IV-B.2)."),
    ParameterSpec(
        "kr",
        list(_TRAJECTORY.kr),
        "Fixed rotational stiffness (Nm/rad, Sec. IV-B.2).",
        constraints="3 values >= 0",
    ),
    _positive(
        "dt", _TRAJECTORY.dt, "s", "The control period (s): one tick per joint state.", constraints="<= action_time"
    ),
    _positive(
        "action_time",
        TRAINED_ACTION_TIME,
        "s",
        "An action's time limit (s): the target may be behind a wall.",
        constraints="at least one tick (dt)",
    ),
    ParameterSpec("tip_z", 0.11, "z of every action's target (m): the peg tip's height above the maze floor."),
    ParameterSpec(
        "goal",
        [0.5035, 0.1, 0.02],
        "x, y, radius (m) of the goal region where an action ends as a success; radius 0 or []: no goal check.",
        constraints="[x, y, radius >= 0], finite, or []",
    ),
    ParameterSpec(
        "nullspace_stiffness",
        10.0,
        "Stiffness toward the posture of the first joint state, in the nullspace (Nm/rad).",
        low=0.0,
        unit="Nm/rad",
    ),
    ParameterSpec(
        "home_start",
        list(_HOMING.start),
        "/bresa_controller/home: where the homing puts the peg tip (x, y, z in m, world): the maze's start.",
        constraints="3 finite numbers",
    ),
    _positive(
        "home_clearance_z",
        _HOMING.clearance_z,
        "m",
        "Tip height of the homing's move over the maze (m): above the walls.",
        constraints=">= home_start's z",
    ),
    _positive("home_speed", _HOMING.speed, "m/s", "Speed of the homing's reference (m/s)."),
    _positive("home_stiffness", _HOMING.stiffness, "N/m", "The homing's K1 = K2 in x-y (N/m); z keeps kz."),
    _positive(
        "home_tolerance", _HOMING.tolerance, "m", "A homing leg ends when the tip is within this of its end (m)."
    ),
    _positive(
        "home_force_limit",
        _HOMING.force_limit,
        "N",
        "A contact force over this (N) stops the homing: it answers success: false, holding.",
    ),
    _positive("home_timeout", _HOMING.timeout, "s", "Seconds of ticks before the homing gives up, holding."),
    _positive(
        "home_release_time",
        _HOMING.release_time,
        "s",
        "At most this long (s) holding at the start of a homing for a contact to relax (after a violation).",
    ),
    ParameterSpec(
        "home_tare",
        False,
        "Tare the F/T sensor at the start after each homing (/bresa_controller/tare; a real sensor: the sim's reads "
        "tared).",
    ),
    ParameterSpec(
        "tare_samples",
        100,
        "/bresa_controller/tare: the bias is the mean of this many readings, holding still.",
        low=1,
    ),
    _positive(
        "tare_max_spread",
        2.0,
        "N",
        "A tare whose readings' force spread by more than this (N) is refused (the arm moved or touched something).",
    ),
    ParameterSpec(
        "stats_path",
        "",
        "Where the tick times go at exit, as JSON (bresa bench graph); empty: nowhere.",
        constraints="a file in an existing directory",
    ),
    thread_priority_spec("the ticks' thread"),
    ParameterSpec(
        "critic_path",
        "",
        "A TorchScript Q_risk to load at start-up (bresa_agent.learning.critic_export); empty: wait for the agent's on "
        "the critic topic.",
    ),
    _age(
        "critic_wait",
        2.0,
        "Bresa: an action that comes before the first critic waits this long (s) for it, then is rejected.",
    ),
    ParameterSpec(
        "wrench_best_effort",
        False,
        "Subscribe to the F/T topic best-effort: for a sensor's driver that publishes so (ROS 2's sensor-data "
        "QoS), which a reliable subscription never matches.",
    ),
    ParameterSpec(
        "world_frames",
        ["world", "panda_link0", "fr3_link0"],
        "The wrench frame_ids whose readings are in world axes (the robot's base is the world's origin); a "
        "reading in any other frame is the sensor's, rotated into the world by the tip's orientation.",
    ),
    ParameterSpec(
        "robot_description",
        "",
        "The URDF of the arm driven, as XML text (ros2_control's robot_description); empty, with urdf_path "
        "empty: the shipped Panda + peg.",
        constraints="its joints are joint_names; it has tip_frame and ft_frame; not with urdf_path",
    ),
    ParameterSpec(
        "urdf_path",
        "",
        "The same URDF from a file (one of the two, or neither).",
        constraints="not with robot_description",
    ),
    ParameterSpec("tip_frame", "peg_tip", "The URDF frame of the end effector x of the impedance law (Eq. 2)."),
    ParameterSpec(
        "ft_frame",
        "peg",
        "The URDF frame a sensor-frame wrench is expressed in (rigidly on the tip's link): the F/T sensor's.",
    ),
)
"""The controller node's parameters (its own; ``topics.*`` beside them: ``TopicNames``)."""


def declare_parameters(node) -> ControllerParameters:
    """Declare every parameter of the table on ``node`` (an rclpy Node) and read them; ValueError on a bad value."""
    from bresa_msgs_py.parameters import declare_table  # (rclpy: only where a node is)

    return controller_parameters(declare_table(node, CONTROLLER_PARAMETERS))


def controller_parameters(v: Mapping[str, Any]) -> ControllerParameters:
    """The record of the values ``v`` (``{name: value}`` of every row, each checked against its row already),
    with the checks that involve other values or a length; ValueError on a bad value."""
    goal = [float(x) for x in (v["goal"] or [])]
    prm = ControllerParameters(
        eps_safe=float(v["eps_safe"]),
        reflex=bool(v["reflex"]),
        dry_run=bool(v["dry_run"]),
        max_state_age=float(v["max_state_age"]),
        max_state_gap=float(v["max_state_gap"]),
        joint_names=tuple(str(x) for x in v["joint_names"]),
        max_wrench_age=float(v["max_wrench_age"]),
        force_limit=float(v["force_limit"]),
        limits=ActionLimits(
            dp_max=float(v["a_max"]), stiffness_min=float(v["stiffness_min"]), stiffness_max=float(v["stiffness_max"])
        ),
        trajectory=TrajectoryConfig(
            speed=float(v["speed"]),
            tolerance=float(v["tolerance"]),
            minor_action_size=float(v["minor_action_size"]),
            minor_action=str(v["minor_action"]),
            kz=float(v["kz"]),
            kr=tuple(float(x) for x in v["kr"]),
            dt=float(v["dt"]),
        ),
        action_time=float(v["action_time"]),
        tip_z=float(v["tip_z"]),
        goal=tuple(goal) if len(goal) == 3 and goal[2] > 0 else None,
        nullspace_stiffness=float(v["nullspace_stiffness"]),
        homing=HomingConfig(
            start=tuple(float(x) for x in v["home_start"]),
            clearance_z=float(v["home_clearance_z"]),
            speed=float(v["home_speed"]),
            stiffness=float(v["home_stiffness"]),
            tolerance=float(v["home_tolerance"]),
            force_limit=float(v["home_force_limit"]),
            timeout=float(v["home_timeout"]),
            release_time=float(v["home_release_time"]),
        ),
        home_tare=bool(v["home_tare"]),
        tare_samples=int(v["tare_samples"]),
        tare_max_spread=float(v["tare_max_spread"]),
        stats_path=str(v["stats_path"]),
        thread_priority=check_priority(v["thread_priority"]),
        critic_path=str(v["critic_path"]),
        critic_wait=float(v["critic_wait"]),
        wrench_best_effort=bool(v["wrench_best_effort"]),
        world_frames=("", *(str(x) for x in v["world_frames"])),
        robot_description=str(v["robot_description"]),
        urdf_path=str(v["urdf_path"]),
        tip_frame=str(v["tip_frame"]),
        ft_frame=str(v["ft_frame"]),
    )
    if len(prm.joint_names) != len(PANDA_JOINTS) or len(set(prm.joint_names)) != len(prm.joint_names):
        raise ValueError(f"joint_names must be {len(PANDA_JOINTS)} different names, got {list(prm.joint_names)}")
    if not (np.isfinite(prm.action_time) and prm.max_ticks >= 1):
        raise ValueError(f"action_time must be at least one tick ({prm.trajectory.dt:g} s), got {prm.action_time}")
    WrenchTare(prm.tare_samples, prm.tare_max_spread)  # bad tare settings: the error now
    for name, value in _numbers(prm):
        if not np.isfinite(value):
            raise ValueError(f"{name} must be a finite number, got {value}")
    if goal and (len(goal) != 3 or not np.all(np.isfinite(goal)) or goal[2] < 0):
        raise ValueError(f"goal must be [x, y, radius >= 0], finite (radius 0 or []: no goal check), got {goal}")
    check_stats_path(prm.stats_path)
    return prm


def _numbers(record, prefix: str = ""):
    """(name, value) of every number in ``record`` and the records in it (``trajectory.speed``, ``goal[2]``)."""
    for f in fields(record):
        value = getattr(record, f.name)
        if is_dataclass(value):
            yield from _numbers(value, f"{prefix}{f.name}.")
        elif isinstance(value, tuple):
            yield from ((f"{prefix}{f.name}[{i}]", v) for i, v in enumerate(value) if isinstance(v, float))
        elif isinstance(value, float):
            yield f"{prefix}{f.name}", value
