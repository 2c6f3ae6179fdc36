"""The sim node in this process over real DDS (its own domain): in real-time mode it applies the commands
that arrive even when its ticks run late, as they do on a loaded machine, rejects malformed ones, and
pushes the peg at random when its push_* parameters say so."""

import os
import threading
import time
from contextlib import contextmanager

import numpy as np
import pytest

from ros_domains import ros_domain

DOMAIN_ID = ros_domain(6)


@contextmanager
def real_time_sim(*params: str, patch=lambda sim: None):
    """A real-time SimNode in this process with ``-p`` ``params``, ``patch(sim)`` applied, and its loop on a
    thread as the node's main runs it; yields (sim, a publisher of effort commands), the loop running."""
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ["ROS_DOMAIN_ID"] = DOMAIN_ID
    import rclpy
    from rclpy.node import Node
    from std_msgs.msg import Float64MultiArray

    from bresa_msgs_py.qos import sensor_qos
    from bresa_msgs_py.shutdown import quiet_on_shutdown
    from bresa_sim.sim_node import SimNode

    rclpy.init(args=["--ros-args", "-p", "mode:=realtime", *[a for p in params for a in ("-p", p)]])
    sim, probe = SimNode(), Node("probe")
    patch(sim)
    pub = probe.create_publisher(Float64MultiArray, "/joint_group_effort_controller/commands", sensor_qos())

    def run():
        with quiet_on_shutdown():  # as the node's main runs it: a publish racing the shutdown is no error
            sim.run()

    loop = threading.Thread(target=run, daemon=True)
    try:
        deadline = time.monotonic() + 10.0
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            time.sleep(0.01)
        loop.start()
        yield sim, pub
    finally:
        rclpy.shutdown()  # the loop ends with the context
        loop.join(timeout=5.0)
        sim.hot.destroy()
        probe.destroy_node()
        sim.destroy_node()
    assert not loop.is_alive()


def publish_for(pub, seconds: float, tau: np.ndarray) -> None:
    from bresa_msgs_py.robot import EffortCommand

    end = time.monotonic() + seconds
    while time.monotonic() < end:
        pub.publish(EffortCommand(tau).to_msg())
        time.sleep(0.002)


TAU = np.array([0.5, -0.25, 0.0, 0.1, 0.0, 0.0, 0.0])


def test_a_late_real_time_tick_still_takes_the_commands_that_came(monkeypatch):
    from bresa_msgs_py.robot import EffortCommand

    def late(sim):
        publish = sim._publish

        def late_publish():  # publishing that takes most of the 1 ms period leaves no time for the timed wait
            publish()
            time.sleep(0.0009)

        monkeypatch.setattr(sim, "_publish", late_publish)

    with real_time_sim(
        "randomize_spheres:=false",
        "command_timeout:=0.0",
        "push_force:=5.0",
        "push_rate:=20.0",
        "push_duration:=0.01",
        patch=late,
    ) as (sim, pub):  # random pushes
        publish_for(pub, 1.0, TAU)
        assert sim.ticks > 100
        np.testing.assert_allclose(sim.tau, TAU)
        assert len(sim.physics.push_log) > 0 and all(
            np.hypot(fx, fy) == pytest.approx(5.0) for _, fx, fy, _ in sim.physics.push_log
        )
        assert len(sim.latencies) > 50  # states answered by a command the sim took
        # malformed commands (the topic is taken serialized): rejected and counted, the last torque held
        for k, bad in enumerate(
            (
                b"\x00\x01\x00\x00junk",
                EffortCommand(TAU).to_cdr()[:-8],
                EffortCommand(TAU).to_cdr().replace(np.float64(0.5).tobytes(), np.float64("nan").tobytes()),
            )
        ):
            pub.publish(bad)
            end = time.monotonic() + 5.0
            while sim.rejected <= k and time.monotonic() < end:
                time.sleep(0.005)
        assert sim.rejected == 3
        np.testing.assert_allclose(sim.tau, TAU)


def test_a_real_time_sim_whose_commands_stop_applies_zero_torque_after_command_timeout():
    """As libfranka stops the arm when its controller falls silent (the controller gone, or hung)."""
    with real_time_sim("command_timeout:=0.05") as (sim, pub):
        publish_for(pub, 0.5, TAU)
        np.testing.assert_allclose(sim.tau, TAU)  # applied while the commands come
        time.sleep(0.3)
        assert not sim.tau.any()  # then none for 50 ms: zero torque


def test_a_misspelt_or_bad_parameter_stops_the_sim_with_a_clear_error():
    import subprocess
    import sys
    from pathlib import Path

    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=ros_domain(7))
    for arg, says in (
        ("moed:=lockstep", "unknown parameter of bresa_sim: moed"),
        ("mode:=fast", "mode must be one of realtime, lockstep, got 'fast'"),
        ("push_force:=-2.0", "push_force must be finite and >= 0 N, got -2.0"),
        ("push_force:=5", "expecting type 'DOUBLE': push_force (a double needs a decimal point"),
        ("perturbation_duration:=.nan", "perturbation_duration must be finite and > 0 s, got nan"),
        ("command_timeout:=-1.0", "command_timeout must be finite and >= 0 s, got -1.0"),
        ("stats_path:=/no/such/dir/s.json", "stats_path /no/such/dir/s.json: /no/such/dir is not a"),
    ):
        proc = subprocess.run(
            [str(Path(sys.executable).parent / "maze"), "--ros-args", "-p", arg],
            capture_output=True,
            text=True,
            timeout=120,
            env=env,
        )
        out = proc.stdout + proc.stderr
        assert proc.returncode == 2 and says in out and "Traceback" not in out, out
