"""The network between the robot's PC and the controller's host, as one process: it relays the driver's joint
states and external wrench to ``/link/joint_states`` and ``/link/wrench``, where the controller under fault
reads them (``topics.joint_states``, ``topics.wrench``). SIGUSR1 cuts it (the controller's host loses the
network); it stays up, cut, until SIGINT.

Why a relay: between processes on one host Fast DDS sends through shared memory, and a send locks a mutex
inside the receiver's port. A receiver stopped or killed while it holds that mutex makes each send to it wait
out Fast DDS's interprocess lock timeout, in the sender's thread (rmw_fastrtps publishes synchronously). The
sim node is one Python thread that publishes the joint states and takes the effort commands, so a send to a
faulted controller would hold the guard's zero in the sim's reader; the driver it stands for publishes from
threads of its own and reaches a controller on another host over UDP. With the relay, the sim never sends to
the process under fault (docs/robot.md).

The relay is two DDS participants, as the network's two ends are two hosts: the one that reads the sim takes
nothing from the controller, and the one that writes to the controller takes the controller's
acknowledgements. With one, a controller stopped in mid-acknowledgement held the port that the sim's 1 kHz
joint states went into, and the sim stalled on it."""

from __future__ import annotations

import signal
import threading

NODE_NAME = "joint_state_link"
OUTPUT_NODE = "_joint_state_link_output"
"""The participant that writes to the controller (hidden: ``ros2 node list`` leaves out ``_`` names)."""
SOURCES = ("/franka/joint_states", "/franka_robot_state_broadcaster/external_wrench_in_base_frame")
"""What the link reads from the sim (the driver's topics): it is their only reader in the rigs that use it."""
TARGETS = ("/link/joint_states", "/link/wrench")
CONTROLLER_REMAP = ("topics.joint_states:=/link/joint_states", "topics.wrench:=/link/wrench")
"""The controller's parameters that make it read the link's topics."""


def main() -> None:
    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from rclpy.executors import ExternalShutdownException
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import JointState

    from bresa_msgs_py.participant import close_participant, own_participant

    cut = threading.Event()
    signal.signal(signal.SIGUSR1, lambda *_: cut.set())
    rclpy.init()
    node = rclpy.create_node(NODE_NAME)
    out = own_participant(OUTPUT_NODE)
    for kind, source, target, qos in (
        (JointState, SOURCES[0], TARGETS[0], 1),
        (WrenchStamped, SOURCES[1], TARGETS[1], qos_profile_sensor_data),
    ):
        pub = out.create_publisher(kind, target, qos)
        node.create_subscription(kind, source, lambda m, pub=pub: cut.is_set() or pub.publish(m), qos, raw=True)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        close_participant(out)
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
