"""The arm as a parameter of the controller: a second URDF (example-robot-data's Panda with franka_ros2's FR3
names, ``fr3_joint1..7``, written here) drives the sim's franka_ros2 profile; a URDF that does not load, lacks
a named frame or has other joints than ``joint_names`` stops the node at start-up (exit 2) naming what is
missing. The executables in processes of their own over DDS on this module's domain (loopback only)."""

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from bresa_core.robot_model import (
    HOME_POSTURE,
    RobotModelError,
    load_arm_model,
    panda_urdf_path,
    robot_description_text,
)

from ros_domains import ros_domain

DOMAIN_ID = ros_domain(27)
BIN = Path(sys.executable).parent
FR3 = tuple(f"fr3_joint{i}" for i in range(1, 8))
FR3_ARGS = ["-p", "joint_names:=[" + ",".join(FR3) + "]", "-p", "tip_frame:=fr3_hand_tcp", "-p", "ft_frame:=fr3_link8"]


def _env() -> dict:
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=DOMAIN_ID, PYTHONUNBUFFERED="1")
    env.pop("ROS_STATIC_PEERS", None)
    return env


@pytest.fixture
def fr3_urdf(tmp_path) -> Path:
    """The Panda of example-robot-data, its links and joints renamed as franka_ros2 names an FR3's."""
    text = re.sub(r'((?:name|link|joint)=")panda_', r"\1fr3_", panda_urdf_path().read_text())
    path = tmp_path / "fr3.urdf"
    path.write_text(text)
    return path


def test_the_renamed_arm_is_the_same_arm_under_its_own_names(fr3_urdf):
    import pinocchio as pin

    arm = load_arm_model(fr3_urdf.read_text(), "fr3_hand_tcp", "fr3_link8", FR3)
    assert tuple(arm.model.names[1:]) == FR3 and arm.model.nq == 7  # the fingers locked
    panda = load_arm_model(
        panda_urdf_path().read_text(), "panda_hand_tcp", "panda_link8", tuple(f"panda_joint{i}" for i in range(1, 8))
    )
    placements = []
    for a in (arm, panda):
        data = a.model.createData()
        pin.framesForwardKinematics(a.model, data, HOME_POSTURE)
        placements.append(data.oMf[a.tip])
    assert np.allclose(placements[0].homogeneous, placements[1].homogeneous)
    # the flange's axes are the hand's turned 45 degrees about z: a wrench in fr3_link8 is rotated by that
    assert np.allclose(arm.ft_rotation @ np.array([1.0, 0.0, 0.0]), [np.sqrt(0.5), np.sqrt(0.5), 0.0])
    shipped = load_arm_model()
    assert shipped.model.nq == 7 and np.allclose(shipped.ft_rotation, np.eye(3))  # the peg on the sensor's axes


@pytest.mark.parametrize(
    "case, says",
    [
        ("tip", "no frame 'fr3_tool' (tip_frame) in the URDF"),
        ("joints", "the URDF lacks the joints ['panda_joint1'"),
        ("order", "are not joint_names"),
        ("apart", "ft_frame 'fr3_link3' and tip_frame 'fr3_hand_tcp' are on links that move apart"),
    ],
)
def test_a_model_that_cannot_be_driven_names_what_is_missing(fr3_urdf, case, says):
    text = fr3_urdf.read_text()
    tip, ft, names = "fr3_hand_tcp", "fr3_link8", FR3
    if case == "tip":
        tip = "fr3_tool"
    elif case == "joints":
        names = tuple(f"panda_joint{i}" for i in range(1, 8))
    elif case == "order":
        names = (FR3[1], FR3[0], *FR3[2:])
    else:
        ft = "fr3_link3"
    with pytest.raises(RobotModelError, match=re.escape(says)):
        load_arm_model(text, tip, ft, names)
    with pytest.raises(RobotModelError, match="give robot_description or urdf_path, not both"):
        robot_description_text(text, str(fr3_urdf))


@pytest.mark.parametrize(
    "case, says",
    [
        ("missing_file", "robot model: urdf_path /no/such/arm.urdf: No such file or directory"),
        ("garbage", "robot model: the URDF does not load"),
        ("frame", "robot model: no frame 'fr3_peg_tip' (tip_frame) in the URDF"),
        ("names", "robot model: the URDF lacks the joints ['panda_joint1'"),
    ],
)
def test_the_controller_stops_at_start_up_with_exit_2_naming_what_is_missing(fr3_urdf, tmp_path, case, says):
    args = [str(BIN / "controller"), "--ros-args", *FR3_ARGS, "-p", f"urdf_path:={fr3_urdf}"]
    if case == "missing_file":
        args[-1] = "urdf_path:=/no/such/arm.urdf"
    elif case == "garbage":
        (tmp_path / "bad.urdf").write_text("<robot name='arm'><link name='a'>")
        args[-1] = f"urdf_path:={tmp_path / 'bad.urdf'}"
    elif case == "frame":
        args += ["-p", "tip_frame:=fr3_peg_tip"]
    else:  # the shipped default joint_names (panda_joint1...), not this URDF's
        args = [str(BIN / "controller"), "--ros-args", *FR3_ARGS[2:], "-p", f"urdf_path:={fr3_urdf}"]
    proc = subprocess.run(args, capture_output=True, text=True, timeout=120, env=_env())
    out = proc.stdout + proc.stderr
    assert proc.returncode == 2 and says in out, out
    assert "Traceback" not in out


def test_the_controller_drives_the_sims_franka_ros2_profile_with_the_fr3_urdf(fr3_urdf, tmp_path):
    """Lockstep: the sim steps only when the controller answers each joint state, so merged joint states
    (every 33rd tick) that keep coming are the controller's ticks on the second URDF."""
    import yaml

    franka = yaml.safe_load((Path(__file__).resolve().parents[1] / "config" / "franka.yaml").read_text())
    topics = franka["/bresa_controller"]["ros__parameters"]["topics"]
    logs = {name: open(tmp_path / f"{name}.log", "w") for name in ("sim", "controller")}
    procs = [
        subprocess.Popen(
            [str(BIN / "maze"), "--ros-args", "-p", "mode:=lockstep", "-p", "profile:=franka_ros2"],
            stdout=logs["sim"],
            stderr=subprocess.STDOUT,
            env=_env(),
            start_new_session=True,
        ),
        subprocess.Popen(
            [
                str(BIN / "controller"),
                "--ros-args",
                *FR3_ARGS,
                "-p",
                f"urdf_path:={fr3_urdf}",
                "-p",
                "max_state_age:=0.0",
                "-p",
                "wrench_best_effort:=true",
                "-p",
                "world_frames:=[base]",
                "-p",
                f"topics.joint_states:={topics['joint_states']}",
                "-p",
                f"topics.wrench:={topics['wrench']}",
            ],
            stdout=logs["controller"],
            stderr=subprocess.STDOUT,
            env=_env(),
            start_new_session=True,
        ),
    ]
    os.environ.update(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=DOMAIN_ID)
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState

    from bresa_msgs_py.qos import stream_qos

    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node("probe", context=context)
    heard: list[tuple[float, np.ndarray]] = []  # (sim time s, effort)
    node.create_subscription(
        JointState,
        "/joint_states",
        lambda m: heard.append((m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec, np.array(m.effort))),
        stream_qos(True, 10),
    )
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        deadline = time.monotonic() + 180
        while not heard or heard[-1][0] < 0.3:  # 300 lockstep ticks, each answered by the controller
            assert time.monotonic() < deadline and all(p.poll() is None for p in procs), (
                tmp_path / "controller.log"
            ).read_text()[-3000:]
            executor.spin_once(timeout_sec=0.1)
        assert "controller up" in (tmp_path / "controller.log").read_text()
        assert any(np.abs(e).max() > 0 for _, e in heard)  # its holding torques
    finally:
        for proc in procs:
            os.killpg(proc.pid, signal.SIGINT)
        codes = [proc.wait(timeout=30) for proc in procs]
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
        rclpy.shutdown(context=context)
        for log in logs.values():
            log.close()
    assert codes == [0, 0]
