"""The maze scene in MuJoCo, built from the same URDF that Pinocchio loads in the controller.

``build_spec`` loads ``bresa_core.robot_model.panda_peg_urdf`` into an ``MjSpec`` (kinematics and
inertias come from the URDF, no numbers typed here) and adds what a URDF cannot say: torque motors
with the Franka limits, gravity compensation of the arm and tool (the Franka driver adds gravity to the
commanded torques), the F/T sensor site with force and torque sensors, the maze walls on a base plate,
three free spheres, and a ``home`` keyframe with the peg at the start (solved by IK). Only the peg
collides with the maze and the spheres; the arm's meshes are visual.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from bresa_core.ik import solve_ik
from bresa_core.robot_model import (
    ARM_JOINTS,
    HOME_POSTURE,
    TORQUE_LIMITS,
    ToolConfig,
    load_pinocchio,
    panda_peg_urdf,
)
from bresa_sim.maze.layout import MazeLayout

TIMESTEP = 0.001
"""1 kHz, the Franka control rate."""
FT_SITE = "ft_site"
TIP_SITE = "peg_tip_site"
SPHERES = ("sphere_0", "sphere_1", "sphere_2")
TOOL_BODIES = ("ft_sensor", "peg", "peg_tip")
CONTACT = 1
"""contype / conaffinity bit of the bodies that touch: the peg, the maze, the spheres."""
JOINT_DAMPING = 1.0
"""Viscous friction of each arm joint (Nm s/rad), as in MuJoCo Menagerie's Panda; the URDF's 0.003 is none.
The paper's K_r leaves yaw free (stiffness 0, so no damping either), and with frictionless joints the peg
rolled along a wall like a wheel: joint 7 at 6.6 rad/s (the Franka's limit: 2.61) and past its position
limit in random-action episodes. A real arm's joint friction holds it; at 1.0, |dq7| stays under 0.2 rad/s."""
PEG_FRICTION = (0.3, 0.005, 0.0001)
"""The peg's contact friction (sliding, torsional, rolling); it has the contacts' priority, so it is what
the peg meets the walls, the plate and the spheres with (MuJoCo otherwise takes the larger of two geoms',
and the walls' default 1.0 won)."""
SCENE_VERSION = 2
"""Bumped when the scene's physics changes (2: ``JOINT_DAMPING``, ``PEG_FRICTION`` in effect), so that an
offline dataset cached before is collected anew (``bresa_agent.training.seed_run.offline_dataset``) and a run begun
before is not resumed (its ``layout.json``: ``bresa_agent.out_dir.layout_json``)."""


def home_pose(layout: MazeLayout, tool: ToolConfig = ToolConfig()) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(q_home (7,), tip position (3,), tip rotation (3, 3)): the peg at the start, pointing down as at
    the SRDF's default posture."""
    import pinocchio as pin

    model, data, tip = load_pinocchio(tool)
    pin.forwardKinematics(model, data, HOME_POSTURE)
    rotation = pin.updateFramePlacement(model, data, tip).rotation.copy()
    position = np.array([*layout.start, layout.floor_z + layout.tip_height])
    q = solve_ik(model, data, tip, position, rotation, HOME_POSTURE)
    return q, position, rotation


def _box(body, name: str, center, half_size, rgba, yaw: float = 0.0, contact: bool = True):
    geom = body.add_geom(
        name=name,
        type=mujoco.mjtGeom.mjGEOM_BOX,
        pos=list(center),
        size=list(half_size),
        rgba=rgba,
        quat=[math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)],
    )
    geom.contype = geom.conaffinity = CONTACT if contact else 0
    return geom


def build_spec(layout: MazeLayout, tool: ToolConfig = ToolConfig()) -> mujoco.MjSpec:
    """The whole scene as an MjSpec (``spec.to_xml()`` writes it as MJCF)."""
    spec = mujoco.MjSpec.from_string(panda_peg_urdf(tool, for_mujoco=True))
    spec.modelname = "bresa_maze"
    spec.option.timestep = TIMESTEP
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    # Spheres at rest sleep (MuJoCo >= 3.4) until the peg or a woken sphere touches them: their contacts
    # with the table were half of each step's cost (``bresa bench control`` shows the real-time factor).
    # The actuated arm never sleeps.
    spec.option.enableflags |= mujoco.mjtEnableBit.mjENBL_SLEEP

    robot_bodies = [b for b in spec.bodies if b.name.startswith("panda_") or b.name in TOOL_BODIES]
    for body in robot_bodies:
        body.gravcomp = 1.0  # the driver's gravity compensation (Franka torques exclude gravity)
        for geom in body.geoms:
            geom.contype = geom.conaffinity = 0
            geom.group = 1
            geom.rgba = [0.92, 0.92, 0.95, 1.0]
    peg = spec.body("peg")
    (peg_geom,) = peg.geoms
    peg_geom.name = "peg"
    peg_geom.contype = peg_geom.conaffinity = CONTACT
    peg_geom.group = 0
    peg_geom.rgba = [0.8, 0.5, 0.2, 1.0]
    peg_geom.friction = list(PEG_FRICTION)
    peg_geom.priority = 1
    spec.body("ft_sensor").geoms[0].rgba = [0.2, 0.2, 0.2, 1.0]
    peg.add_site(name=FT_SITE, pos=[0, 0, 0], size=[0.005, 0, 0])  # the sensor's measuring frame
    spec.body("peg_tip").add_site(name=TIP_SITE, pos=[0, 0, 0], size=[0.004, 0, 0], rgba=[1, 0, 0, 1])
    spec.add_sensor(
        name="ft_force", type=mujoco.mjtSensor.mjSENS_FORCE, objtype=mujoco.mjtObj.mjOBJ_SITE, objname=FT_SITE
    )
    spec.add_sensor(
        name="ft_torque", type=mujoco.mjtSensor.mjSENS_TORQUE, objtype=mujoco.mjtObj.mjOBJ_SITE, objname=FT_SITE
    )
    for name in ARM_JOINTS:
        spec.joint(name).damping = [JOINT_DAMPING, 0.0, 0.0]
    for name, limit in zip(ARM_JOINTS, TORQUE_LIMITS):
        spec.add_actuator(
            name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT, ctrllimited=1, ctrlrange=[-limit, limit]
        )

    world = spec.worldbody
    world.add_light(name="top", pos=[0.5, 0.0, 1.5], dir=[0, 0, -1])
    floor = world.add_geom(
        name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[1.5, 1.5, 0.05], rgba=[0.35, 0.38, 0.42, 1]
    )
    floor.contype = floor.conaffinity = 0
    low, high = layout.bounds()
    plate_half = [(high[0] - low[0]) / 2, (high[1] - low[1]) / 2, layout.floor_z / 2]
    _box(
        world,
        "base_plate",
        [(high[0] + low[0]) / 2, (high[1] + low[1]) / 2, layout.floor_z / 2],
        plate_half,
        [0.75, 0.7, 0.6, 1],
    )
    z = layout.floor_z + layout.wall_height / 2
    for i, wall in enumerate(layout.walls()):
        _box(
            world,
            f"wall_{i}",
            [*wall.center, z],
            [*wall.half_size, layout.wall_height / 2],
            [0.3, 0.45, 0.7, 1],
            wall.yaw,
        )
    for name in SPHERES[: len(layout.sphere_arc)]:
        body = world.add_body(name=name, pos=[0, 0, layout.floor_z + layout.sphere_radius])
        body.add_freejoint(name=name)
        geom = body.add_geom(
            name=name,
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            size=[layout.sphere_radius, 0, 0],
            mass=layout.sphere_mass,
            rgba=[0.85, 0.15, 0.15, 1],
            condim=6,
            friction=[0.5, 0.005, 0.0005],
        )
        geom.contype = geom.conaffinity = CONTACT
    q_home, _, _ = home_pose(layout, tool)
    spheres = layout.sphere_positions()
    qpos = list(q_home)
    for p in spheres:
        qpos += [p[0], p[1], layout.floor_z + layout.sphere_radius, 1.0, 0.0, 0.0, 0.0]
    spec.add_key(name="home", qpos=qpos, ctrl=[0.0] * len(ARM_JOINTS))
    return spec


def build_model(layout: MazeLayout, tool: ToolConfig = ToolConfig()) -> mujoco.MjModel:
    return build_spec(layout, tool).compile()
