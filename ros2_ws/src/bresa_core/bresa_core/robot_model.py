"""The robot description shared by the controller (Pinocchio) and the simulation (MuJoCo).

The Franka Panda URDF of ``example-robot-data`` with the gripper removed and, on the flange
(``panda_link8``), a 6-axis F/T sensor and a peg-shaped tool (Sec. IV-A.2: 30 mm diameter, 55 mm
long). The frames of the tool are:

- ``ft_sensor``: the sensor body, from the flange;
- ``peg``: the sensor's measuring frame, where the peg is mounted (MuJoCo's force/torque site);
- ``peg_tip``: the end of the peg, the end effector x of the impedance law (Eq. 2).

Both Pinocchio and MuJoCo load the same generated URDF text, so their kinematics and inertias agree by
construction; only the MuJoCo copy adds a ``<mujoco>`` compiler element and absolute mesh paths.
"""

from __future__ import annotations

import functools
import importlib.metadata
import math
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bresa_msgs_py.checks import require_positive

ARM_JOINTS = tuple(f"panda_joint{i}" for i in range(1, 8))
"""The seven torque-controlled joints, in order."""
GRIPPER_LINKS = ("panda_hand", "panda_hand_tcp", "panda_leftfinger", "panda_rightfinger")
"""Links of the Franka Hand, replaced by the F/T sensor and the peg."""
TORQUE_LIMITS = np.array([87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0])
"""Franka joint torque limits (Nm)."""
TORQUE_RATE_LIMIT = 1000.0
"""Franka joint torque rate limit (Nm/s): 1 Nm per 1 kHz tick."""
HOME_POSTURE = np.array([0.0, -0.785398, 0.0, -2.35619, 0.0, 1.5707, 0.785398])
"""The ``default`` group state of the SRDF in example-robot-data (the nullspace posture seed)."""


@dataclass(frozen=True)
class ToolConfig:
    """The F/T sensor and the peg on the flange (Sec. IV-A.2)."""

    sensor_length: float = 0.0333
    """Sensor height along the flange axis (m), an ATI Mini45-sized sensor."""
    sensor_radius: float = 0.0225
    sensor_mass: float = 0.0917
    """kg (Mini45)."""
    peg_length: float = 0.055
    """Sec. IV-A.2: 55 mm."""
    peg_radius: float = 0.015
    """Sec. IV-A.2: 30 mm diameter."""
    peg_density: float = 2700.0
    """kg/m^3 (aluminium); the peg's mass follows from its volume."""

    def __post_init__(self) -> None:
        require_positive(
            "tool.", self, "sensor_length", "sensor_radius", "sensor_mass", "peg_length", "peg_radius", "peg_density"
        )

    @property
    def peg_mass(self) -> float:
        return self.peg_density * math.pi * self.peg_radius**2 * self.peg_length


def example_robot_data_dir(ament_prefix_path: str | None = None, distribution: str = "example-robot-data") -> Path:
    """``share/example-robot-data``: the one of the installed ``distribution`` wheel (in its cmeel prefix, wherever
    Pinocchio comes from: its wheel in a checkout, ROS's apt in the Docker image), else the first prefix of
    ``ament_prefix_path`` (default: ``AMENT_PREFIX_PATH``) that has one (a ROS or source install of it)."""
    candidates = []
    try:
        wheel = importlib.metadata.distribution(distribution)
    except importlib.metadata.PackageNotFoundError:
        pass
    else:
        candidates.append(Path(wheel.locate_file("cmeel.prefix/share/example-robot-data")))
    if ament_prefix_path is None:
        ament_prefix_path = os.environ.get("AMENT_PREFIX_PATH", "")
    candidates += [
        Path(prefix) / "share" / "example-robot-data" for prefix in ament_prefix_path.split(os.pathsep) if prefix
    ]
    for path in candidates:
        if path.is_dir():
            return path
    raise FileNotFoundError(
        f"example-robot-data not found (looked in {[str(path) for path in candidates]}); install the pinned requirements"
    )


def panda_urdf_path() -> Path:
    return example_robot_data_dir() / "robots" / "panda_description" / "urdf" / "panda.urdf"


def _cylinder_inertia(mass: float, radius: float, length: float) -> tuple[float, float, float]:
    side = mass * (3.0 * radius**2 + length**2) / 12.0
    return side, side, mass * radius**2 / 2.0


def _fixed_link(
    robot: ET.Element, name: str, parent: str, z: float, mass: float = 0.0, cylinder: tuple[float, float] | None = None
) -> None:
    """A link on a fixed joint ``z`` along the parent's z axis; with ``cylinder`` (radius, length) it has
    that inertia and collision shape, centered halfway along."""
    link = ET.SubElement(robot, "link", name=name)
    if cylinder is not None:
        radius, length = cylinder
        ixx, iyy, izz = _cylinder_inertia(mass, radius, length)
        inertial = ET.SubElement(link, "inertial")
        ET.SubElement(inertial, "origin", xyz=f"0 0 {length / 2}", rpy="0 0 0")
        ET.SubElement(inertial, "mass", value=f"{mass:.9g}")
        ET.SubElement(
            inertial, "inertia", ixx=f"{ixx:.9g}", ixy="0", ixz="0", iyy=f"{iyy:.9g}", iyz="0", izz=f"{izz:.9g}"
        )
        collision = ET.SubElement(link, "collision")
        ET.SubElement(collision, "origin", xyz=f"0 0 {length / 2}", rpy="0 0 0")
        geometry = ET.SubElement(collision, "geometry")
        ET.SubElement(geometry, "cylinder", radius=f"{radius}", length=f"{length}")
    joint = ET.SubElement(robot, "joint", name=f"{name}_joint", type="fixed")
    ET.SubElement(joint, "origin", xyz=f"0 0 {z}", rpy="0 0 0")
    ET.SubElement(joint, "parent", link=parent)
    ET.SubElement(joint, "child", link=name)


@functools.lru_cache(maxsize=8)
def panda_peg_urdf(tool: ToolConfig = ToolConfig(), for_mujoco: bool = False) -> str:
    """The URDF text of the arm with the sensor and peg; ``for_mujoco`` adds the compiler element."""
    source = panda_urdf_path()
    robot = ET.fromstring(source.read_text())
    for link in [node for node in robot.findall("link") if node.get("name") in GRIPPER_LINKS]:
        robot.remove(link)
    for joint in [j for j in robot.findall("joint") if j.find("child").get("link") in GRIPPER_LINKS]:
        robot.remove(joint)
    _fixed_link(robot, "ft_sensor", "panda_link8", 0.0, tool.sensor_mass, (tool.sensor_radius, tool.sensor_length))
    _fixed_link(robot, "peg", "ft_sensor", tool.sensor_length, tool.peg_mass, (tool.peg_radius, tool.peg_length))
    _fixed_link(robot, "peg_tip", "peg", tool.peg_length)
    package_root = example_robot_data_dir().parent  # package://example-robot-data/... resolves under share/
    for mesh in robot.iter("mesh"):
        filename = mesh.get("filename", "")
        if filename.startswith("package://"):
            mesh.set("filename", str(package_root / filename[len("package://") :]))
    if for_mujoco:
        # MuJoCo cannot read the .dae visuals: the collision STLs serve as visuals. Keep fixed links as
        # bodies so that the F/T sensor measures the peg's interaction with the sensor body.
        extension = ET.Element("mujoco")
        ET.SubElement(
            extension,
            "compiler",
            fusestatic="false",
            discardvisual="true",
            strippath="false",
            balanceinertia="true",
            angle="radian",
        )
        robot.insert(0, extension)
    return ET.tostring(robot, encoding="unicode")


def load_pinocchio(tool: ToolConfig = ToolConfig(), gravity: bool = False):
    """(model, data, tip_frame_id) of Pinocchio on the arm URDF; the seven arm joints only.

    Without ``gravity`` the model's gravity is zero, so ``nonLinearEffects`` is the Coriolis and
    centrifugal term alone: gravity is compensated by the robot (Franka driver) or the simulation."""
    import pinocchio as pin

    model = pin.buildModelFromXML(panda_peg_urdf(tool))
    names = tuple(model.names)[1:]
    if names != ARM_JOINTS:
        raise ValueError(f"expected the joints {ARM_JOINTS}, the URDF has {names}")
    if not gravity:
        model.gravity.linear[:] = 0.0
    return model, model.createData(), model.getFrameId("peg_tip")


class RobotModelError(ValueError):
    """A robot description the controller cannot drive: it says what is missing (the node exits 2)."""


@dataclass(frozen=True)
class ArmModel:
    """The Pinocchio model the controller drives, with its tool's frames."""

    model: object
    """pinocchio.Model of the 7 arm joints (others locked at zero), zero gravity (the driver compensates it)."""
    tip: int
    """The frame id of ``tip_frame``: the end effector x of the impedance law (Eq. 2)."""
    ft_rotation: np.ndarray
    """(3, 3) R_tip_ft: the F/T frame's axes in the tip's (constant: the two are rigidly attached)."""


DEFAULT_TIP_FRAME, DEFAULT_FT_FRAME = "peg_tip", "peg"
"""The shipped model's tool frames (the peg's end; the sensor's measuring frame, where the peg is mounted)."""


def robot_description_text(robot_description: str = "", urdf_path: str = "") -> str | None:
    """The URDF text of the ``robot_description`` parameter (ros2_control's convention: the XML itself) or of the
    file ``urdf_path``; None for neither (the shipped Panda + peg). RobotModelError for both, or a file that
    does not read."""
    if robot_description and urdf_path:
        raise RobotModelError("robot model: give robot_description or urdf_path, not both")
    if not urdf_path:
        return robot_description or None
    try:
        return Path(urdf_path).read_text()
    except OSError as exc:
        raise RobotModelError(f"robot model: urdf_path {urdf_path}: {exc.strerror or exc}") from None


def load_arm_model(
    urdf: str | None = None,
    tip_frame: str = DEFAULT_TIP_FRAME,
    ft_frame: str = DEFAULT_FT_FRAME,
    joint_names: tuple[str, ...] | None = None,
) -> ArmModel:
    """The controller's model of the arm in ``urdf`` (None: the shipped Panda + peg, whose joints the driver's
    ``joint_names`` map onto in order). A given URDF's movable joints other than ``joint_names`` (fingers)
    are locked at zero; then its joints must be ``joint_names``, in that order. RobotModelError naming what is
    wrong: a URDF that does not load, a missing joint or frame, an F/T frame not rigidly on the tip's link."""
    import pinocchio as pin

    if urdf is None:
        model = pin.buildModelFromXML(panda_peg_urdf(ToolConfig()))
        names = ARM_JOINTS
    else:
        try:
            model = pin.buildModelFromXML(urdf)
        except (ValueError, RuntimeError) as exc:
            raise RobotModelError(f"robot model: the URDF does not load: {str(exc).splitlines()[0]}") from None
        names = tuple(joint_names or ())
        present = set(model.names[1:])
        missing = [name for name in names if name not in present]
        if missing:
            raise RobotModelError(
                f"robot model: the URDF lacks the joints {missing} of joint_names; it has {list(model.names[1:])}"
            )
        others = [model.getJointId(name) for name in model.names[1:] if name not in names]
        if others:
            model = pin.buildReducedModel(model, others, pin.neutral(model))
        if tuple(model.names[1:]) != names:
            raise RobotModelError(
                f"robot model: the URDF's joints {list(model.names[1:])} are not joint_names "
                f"{list(names)} in that order"
            )
    if model.nq != len(ARM_JOINTS) or model.nv != len(ARM_JOINTS):
        raise RobotModelError(
            f"robot model: {model.nq} joint coordinates, the controller drives {len(ARM_JOINTS)} revolute joints"
        )
    frames = {}
    for role, name in (("tip_frame", tip_frame), ("ft_frame", ft_frame)):
        if not model.existFrame(name):
            raise RobotModelError(
                f"robot model: no frame {name!r} ({role}) in the URDF; its links: "
                f"{[f.name for f in model.frames if f.type == pin.FrameType.BODY]}"
            )
        frames[role] = model.getFrameId(name)
    tip, ft = frames["tip_frame"], frames["ft_frame"]
    if model.frames[tip].parentJoint != model.frames[ft].parentJoint:
        raise RobotModelError(
            f"robot model: ft_frame {ft_frame!r} and tip_frame {tip_frame!r} are on links that "
            f"move apart (a sensor reading would need another joint's angle)"
        )
    rotation = model.frames[tip].placement.rotation.T @ model.frames[ft].placement.rotation
    model.gravity.linear[:] = 0.0
    return ArmModel(model, tip, np.array(rotation, dtype=np.float64))
