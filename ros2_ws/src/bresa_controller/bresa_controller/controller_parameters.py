"""The controller node's parameters: declared on the node with their defaults, read once into a frozen
record and checked, so that a bad value stops the node at start-up with the reason (exit 2).

The defaults are the sim's (``config/controller.yaml`` sets the same); ``config/franka.yaml`` overrides
what differs on the robot (``dry_run``, ``max_wrench_age``, ``home_tare``, the real-time priority).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, fields, is_dataclass

import numpy as np

from bresa_controller.ft_tare import WrenchTare
from bresa_controller.homing import HomingConfig
from bresa_controller.impedance import ImpedanceConfig
from bresa_controller.trajectory_controller import TrajectoryConfig
from bresa_msgs_py.events import ActionLimits
from bresa_msgs_py.realtime import check_priority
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
    the shipped Panda + peg (``bresa_controller.robot_model``), onto whose joints ``joint_names`` map in order.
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


def declare_parameters(node) -> ControllerParameters:
    """Declare every parameter on ``node`` (an rclpy Node) and read them; ValueError on a bad value."""

    def p(name, default):
        return node.declare_parameter(name, default).value

    # the trajectory's defaults are the training defaults (bresa_agent's maze.yaml), which the agent checks
    d, h = (
        dataclasses.replace(TrajectoryConfig(), speed=TRAINED_SPEED, minor_action=TRAINED_MINOR_ACTION),
        HomingConfig(),
    )
    a_max = float(p("a_max", 0.03))
    goal = [float(v) for v in (p("goal", [0.5035, 0.1, 0.02]) or [])]
    prm = ControllerParameters(
        eps_safe=float(p("eps_safe", 0.45)),
        reflex=bool(p("reflex", True)),
        dry_run=bool(p("dry_run", False)),
        max_state_age=float(p("max_state_age", 0.01)),
        max_state_gap=float(p("max_state_gap", 0.5)),
        joint_names=tuple(str(v) for v in p("joint_names", list(PANDA_JOINTS))),
        max_wrench_age=float(p("max_wrench_age", 0.0)),
        force_limit=float(p("force_limit", 30.0)),
        limits=ActionLimits(
            dp_max=a_max,
            stiffness_min=float(p("stiffness_min", 300.0)),
            stiffness_max=float(p("stiffness_max", 1000.0)),
        ),
        trajectory=TrajectoryConfig(
            speed=float(p("speed", d.speed)),
            tolerance=float(p("tolerance", d.tolerance)),
            minor_action_size=float(p("minor_action_size", d.minor_action_size)),
            minor_action=str(p("minor_action", d.minor_action)),
            kz=float(p("kz", d.kz)),
            kr=tuple(float(v) for v in p("kr", list(d.kr))),
            dt=float(p("dt", d.dt)),
        ),
        action_time=float(p("action_time", TRAINED_ACTION_TIME)),
        tip_z=float(p("tip_z", 0.11)),
        goal=tuple(goal) if len(goal) == 3 and goal[2] > 0 else None,
        nullspace_stiffness=float(p("nullspace_stiffness", 10.0)),
        homing=HomingConfig(
            start=tuple(float(v) for v in p("home_start", list(h.start))),
            clearance_z=float(p("home_clearance_z", h.clearance_z)),
            speed=float(p("home_speed", h.speed)),
            stiffness=float(p("home_stiffness", h.stiffness)),
            tolerance=float(p("home_tolerance", h.tolerance)),
            force_limit=float(p("home_force_limit", h.force_limit)),
            timeout=float(p("home_timeout", h.timeout)),
            release_time=float(p("home_release_time", h.release_time)),
        ),
        home_tare=bool(p("home_tare", False)),
        tare_samples=int(p("tare_samples", 100)),
        tare_max_spread=float(p("tare_max_spread", 2.0)),
        stats_path=str(p("stats_path", "")),
        thread_priority=check_priority(p("thread_priority", 0)),
        critic_path=str(p("critic_path", "")),
        critic_wait=float(p("critic_wait", 2.0)),
        wrench_best_effort=bool(p("wrench_best_effort", False)),
        world_frames=("", *(str(v) for v in p("world_frames", ["world", "panda_link0", "fr3_link0"]))),
        robot_description=str(p("robot_description", "")),
        urdf_path=str(p("urdf_path", "")),
        tip_frame=str(p("tip_frame", "peg_tip")),
        ft_frame=str(p("ft_frame", "peg")),
    )
    for name in ("max_state_age", "max_state_gap", "max_wrench_age", "critic_wait", "nullspace_stiffness"):
        if not (np.isfinite(getattr(prm, name)) and getattr(prm, name) >= 0):
            raise ValueError(f"{name} must be >= 0, got {getattr(prm, name)}")
    if len(prm.joint_names) != len(PANDA_JOINTS) or len(set(prm.joint_names)) != len(prm.joint_names):
        raise ValueError(f"joint_names must be {len(PANDA_JOINTS)} different names, got {list(prm.joint_names)}")
    if not (np.isfinite(prm.eps_safe) and 0 <= prm.eps_safe <= 1):
        raise ValueError(f"eps_safe must be in [0, 1], got {prm.eps_safe}")
    if not (np.isfinite(prm.force_limit) and prm.force_limit > 0):
        raise ValueError(f"force_limit must be > 0 N, got {prm.force_limit}")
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
