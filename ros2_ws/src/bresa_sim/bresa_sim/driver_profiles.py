"""The driver interfaces the sim node can present (its ``profile`` parameter). Pure: no rclpy, no MuJoCo.

``bresa`` (the default) is the graph's own: joint states on ``topics.joint_states``, the F/T wrench on
``topics.wrench`` in world axes (frame ``world``), reliable 1 kHz streams, and zero torque once the
commands stop for ``command_timeout``.

``franka_ros2`` is what a Franka FR3 under franka_ros2 offers the controller, so that the robot-path tests
run against the driver's behaviour and not a friendlier one. Each fact and the file it comes from:

- Joint states at the controller manager's 1 kHz on ``/franka/joint_states``: ``update_rate: 1000``
  (frankarobotics/franka_ros2 ``franka_bringup/config/controllers.yaml``); joint_state_broadcaster is
  spawned with ``--remap joint_states:=franka/joint_states`` (``franka_bringup/launch/franka.launch.py``,
  ``joint_state_publisher_sources[0]``), and it publishes with rclcpp's SystemDefaultsQoS: reliable,
  volatile (ros-controls/ros2_controllers ``joint_state_broadcaster/src/joint_state_broadcaster.cpp``),
  stamped with the controller manager's time of the update.
- ``/joint_states`` is joint_state_publisher's merge of ``franka/joint_states`` and
  ``franka_gripper/joint_states`` at ``joint_state_rate``, default 30 Hz (``franka.launch.py``), published
  reliable with depth 10 and stamped with its own clock when its timer fires, not with the measurement's
  time (ros/joint_state_publisher ``joint_state_publisher/joint_state_publisher/joint_state_publisher.py``,
  ``timer_callback``). A controller that ticks per message on it ticks at 30 Hz.
- Joint names ``fr3_joint1`` .. ``fr3_joint7``: ``<robot_name>_joint<i>`` for the arm (franka_ros2
  ``franka_semantic_components/src/franka_robot_state.cpp``, ``set_joints_from_urdf``), the robot type
  ``fr3`` being the default (``franka_robot_state_broadcaster/src/franka_robot_state_broadcaster_parameters.yaml``).
- The estimated external wrench on ``/franka_robot_state_broadcaster/external_wrench_in_base_frame``
  (O_F_ext_hat_K) and ``.../external_wrench_in_stiffness_frame`` (K_F_ext_hat_K): the broadcaster's private
  topics ``~/external_wrench_in_base_frame`` and ``~/external_wrench_in_stiffness_frame``
  (``franka_robot_state_broadcaster/include/franka_robot_state_broadcaster/franka_robot_state_broadcaster.hpp``),
  created with ``rclcpp::QoS(1).best_effort()`` (``convenience_qos`` in
  ``franka_robot_state_broadcaster/src/franka_robot_state_broadcaster.cpp``): BEST_EFFORT, KEEP_LAST 1,
  VOLATILE, which no reliable subscription matches. They are published at ``convenience_publish_rate``,
  default 1000 Hz (``franka_robot_state_broadcaster_parameters.yaml``). The base-frame wrench's frame_id is
  the URDF's root link and the stiffness-frame one's the stiffness link, the flange without a hand
  (``initialize_robot_state_msg`` in ``franka_robot_state.cpp``: ``link_names[kBaseLinkIndex]``,
  ``link_names[kStiffnessLinkIndex]``); on today's FR3 description the root is ``base`` (what a user's
  live system shows), the flange ``fr3_link8``.
- The effort input of ``effort_controllers/JointGroupEffortController``: ``~/commands``,
  std_msgs/Float64MultiArray, subscribed with SystemDefaultsQoS keep_last(``queue_size``, default 1)
  (ros-controls/ros2_controllers ``forward_command_controller/src/forward_controllers_base.cpp``,
  ``forward_command_controller/src/forward_command_controller_parameters.yaml``); a message with a
  non-finite value is dropped, and ``update`` writes the last command to the joints every cycle, with no
  timeout (the same file): a torque outlives the node that sent it. Only deactivating the controller
  zeroes the joints (``effort_controllers/src/joint_group_effort_controller.cpp``, ``on_deactivate``).
  Named ``joint_group_effort_controller`` in the entry we ship for franka_bringup's controllers.yaml
  (``bresa_controller/config/franka_ros2_controllers.yaml``), its topic is
  ``/joint_group_effort_controller/commands``.

Departures of the sim under this profile: the joint states' effort field is the commanded torque that the
sim applies (the real one is tau_J, the measured torque, gravity included), so that a test reads there what
the effort controller holds; a command of the wrong length is rejected and the last one kept (the real
controller's update returns an error); the wrench's torque is about the F/T sensor's point, not the
stiffness frame's origin.
"""

from __future__ import annotations

from dataclasses import dataclass

from bresa_msgs_py.robot import PANDA_JOINTS

FR3_JOINTS: tuple[str, ...] = tuple(f"fr3_joint{i}" for i in range(1, 8))
"""franka_ros2's names of an FR3's joints, in order."""


@dataclass(frozen=True)
class StreamQoS:
    """The QoS of one stream, as data (the sim node builds the rclpy profile: ``bresa_msgs_py.qos.stream_qos``)."""

    reliable: bool
    """RELIABLE, else BEST_EFFORT."""
    depth: int
    """KEEP_LAST depth."""


@dataclass(frozen=True)
class WrenchStream:
    """One published wrench: its topic, frame_id, and whether it is in world (base) axes or the flange's."""

    topic: str
    frame_id: str
    flange_axes: bool = False
    """True: the force and torque rotated into the flange's axes (K_F_ext_hat_K); else world (base) axes."""


@dataclass(frozen=True)
class DriverProfile:
    """The interface of one driver: topics, QoS, frame ids, joint names and how commands are held."""

    name: str
    joint_names: tuple[str, ...]
    joint_states: str | None
    """The 1 kHz joint-state topic (None: the sim's ``topics.joint_states``)."""
    joint_states_qos: StreamQoS
    merged_joint_states: str | None
    """joint_state_publisher's merged topic, published at ``merged_rate`` (None: none)."""
    merged_rate: float
    """Hz."""
    merged_qos: StreamQoS
    wrenches: tuple[WrenchStream, ...]
    """The wrench streams (empty: the sim's ``topics.wrench`` in frame ``world``)."""
    wrench_qos: StreamQoS
    effort_commands: str | None
    """The effort controller's input (None: the sim's ``topics.effort_commands``)."""
    command_qos: StreamQoS
    holds_last_command: bool
    """True: the last command is applied for ever (``command_timeout`` must be 0)."""
    fixed_topics: tuple[str, ...] = ()
    """TopicNames keys that this profile names itself (setting ``topics.<key>`` then is an error: remap)."""


RELIABLE_1 = StreamQoS(reliable=True, depth=1)
BRESA = DriverProfile(
    name="bresa",
    joint_names=PANDA_JOINTS,
    joint_states=None,
    joint_states_qos=RELIABLE_1,
    merged_joint_states=None,
    merged_rate=0.0,
    merged_qos=RELIABLE_1,
    wrenches=(),
    wrench_qos=RELIABLE_1,
    effort_commands=None,
    command_qos=RELIABLE_1,
    holds_last_command=False,
)
FRANKA_ROS2 = DriverProfile(
    name="franka_ros2",
    joint_names=FR3_JOINTS,
    joint_states="/franka/joint_states",
    joint_states_qos=RELIABLE_1,  # SystemDefaultsQoS (Fast DDS keeps 1)
    merged_joint_states="/joint_states",
    merged_rate=30.0,
    merged_qos=StreamQoS(reliable=True, depth=10),
    wrenches=(
        WrenchStream("/franka_robot_state_broadcaster/external_wrench_in_base_frame", "base"),
        WrenchStream(
            "/franka_robot_state_broadcaster/external_wrench_in_stiffness_frame", "fr3_link8", flange_axes=True
        ),
    ),
    wrench_qos=StreamQoS(reliable=False, depth=1),
    effort_commands="/joint_group_effort_controller/commands",
    command_qos=RELIABLE_1,
    holds_last_command=True,
    fixed_topics=("joint_states", "wrench", "effort_commands"),
)
PROFILES = {p.name: p for p in (BRESA, FRANKA_ROS2)}


def profile(name: str) -> DriverProfile:
    """The profile called ``name``; ValueError naming the known ones."""
    if name not in PROFILES:
        raise ValueError(f"unknown profile {name!r}; one of: {', '.join(PROFILES)}")
    return PROFILES[name]


def merged_every(profile: DriverProfile, dt: float) -> int:
    """Ticks of ``dt`` s between two merged joint-state messages (0: none)."""
    if profile.merged_joint_states is None or profile.merged_rate <= 0:
        return 0
    return max(1, int(round(1.0 / (profile.merged_rate * dt))))


def check_command_timeout(profile: DriverProfile, command_timeout: float) -> None:
    """A driver that holds its last command has no timeout to set: ValueError for a non-zero one."""
    if profile.holds_last_command and command_timeout != 0:
        raise ValueError(
            f"profile {profile.name}: JointGroupEffortController holds the last command for ever; "
            f"command_timeout must be 0, got {command_timeout}"
        )
