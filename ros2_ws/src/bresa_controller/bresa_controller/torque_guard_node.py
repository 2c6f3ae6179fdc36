"""``ros2 run bresa_controller torque_guard``: zero torque when the controller's commands go stale.

franka_ros2's effort controller (effort_controllers/JointGroupEffortController, on forward_command_controller)
writes its last command to the joints every 1 kHz cycle and has no timeout: if the controller node dies
(SIGKILL), hangs (SIGSTOP, a stall) or its messages stop arriving (its host lost the network), the last torque
stays on the arm. This node sits between them: the controller publishes on ``input_topic``
(``/bresa/torque_guard/commands`` in ``franka.yaml``), the guard forwards each valid command to
``output_topic`` (the effort controller's ``/joint_group_effort_controller/commands``) and, once the newest is
older than ``deadline`` (5 ms: five missed ticks), commands zero, and again every ``repeat`` while the silence
lasts (``bresa_controller.torque_guard``). On its own shutdown (Ctrl-C, SIGTERM) it commands zero last and
waits for the effort controller to acknowledge it. A command with a non-finite value, another length than 7
or a torque beyond its joint's limit (``torque_guard.beyond_limits``) is not forwarded and does not count as
one: the deadline runs on.

Why a separate process, and not a stamped command that the receiving side refuses once stale: the receiving
side is franka_ros2's own effort controller, which takes a plain Float64MultiArray and cannot check a stamp;
checking one would need a controller of our own inside the controller manager (C++, built against
ros2_control), which the wheels here cannot build. A process of its own shares none of the controller's
failures: not its crash, not its stalls (the controller's Python, torch, Pinocchio, its garbage collection and
critic loads), not its host. Run it on the robot's PC beside franka_ros2, with ``thread_priority`` (SCHED_FIFO)
as the controller manager has, so that a network loss between the controller's host and the robot's leaves
the guard on the robot's side of it. It does little (a wait, a check, a forward) and allocates nothing per
message, so that it is the least likely part of the chain to stall. What it cannot cover is its own death:
then the effort controller holds the guard's last command, which is why it must stay this small, and why
``bresa launch`` stops the graph when the guard exits.

Its input and its output are two DDS participants (two rclpy contexts), and its input takes best-effort.
Between processes on one host, Fast DDS sends through shared memory, and a send locks a mutex inside the
receiver's port; a process stopped or killed while it holds one makes every send into that port wait out
Fast DDS's interprocess lock timeout, with the sending participant's other sends queued behind it. A
controller stopped in mid-command holds the mutex of the port its commands go to. With one participant,
that port was also where the effort controller's acknowledgements of the guard's output go: the effort
controller's process then stalled on them, its reader locked, and took the guard's zero that much late.
The output participant's port takes nothing from the controller, and the best-effort input reader sends the
controller nothing (no acknowledgements), so that no send of the guard's waits on the controller
(docs/robot.md).
"""

from __future__ import annotations

import signal
import time

import rclpy
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from std_msgs.msg import Float64MultiArray

from bresa_controller.torque_guard import GUARD_PARAMETERS, GuardConfig, StaleTorqueGuard, beyond_limits
from bresa_controller.torque_guard import INPUT_TOPIC as INPUT_TOPIC  # (importable from here too)
from bresa_controller.torque_guard import OUTPUT_TOPIC as OUTPUT_TOPIC
from bresa_msgs_py import cdr
from bresa_msgs_py.contract import ContractError
from bresa_msgs_py.executor_thread import StartupError, prepare_node_process, run_node, start_node
from bresa_msgs_py.hot_loop import HotLoop
from bresa_msgs_py.parameters import declare_table, require_declared
from bresa_msgs_py.participant import close_participant, own_participant
from bresa_msgs_py.qos import sensor_qos
from bresa_msgs_py.realtime import check_priority
from bresa_msgs_py.robot import N_JOINTS, EffortCommand
from bresa_msgs_py.throttle import Throttle

OUTPUT_NODE = "_bresa_torque_guard_output"
"""The output participant's node (hidden: ``ros2 node list`` leaves out names that start with ``_``)."""


class TorqueGuardNode(Node):
    def __init__(self, output: Node) -> None:
        super().__init__("bresa_torque_guard")
        v = declare_table(self, GUARD_PARAMETERS)
        self.config = GuardConfig(float(v["deadline"]), float(v["repeat"]))
        self.input_topic, self.output_topic = str(v["input_topic"]), str(v["output_topic"])
        if self.input_topic == self.output_topic:
            raise ValueError(f"input_topic and output_topic are both {self.input_topic!r}: the guard would hear itself")
        self.thread_priority = check_priority(v["thread_priority"])
        require_declared(self)
        self.guard = StaleTorqueGuard(self.config)
        self.stopping = False
        self.forwarded = self.rejected = 0
        self._log_rejected, self._log_silence, self._log_back = Throttle(1.0), Throttle(1.0), Throttle(1.0)
        self._zero = cdr.float64_array([0.0] * N_JOINTS)
        self.output = output  # the output participant's node (``own_participant``)
        # the effort controller's subscription: SystemDefaultsQoS keep_last(1), reliable (bresa_sim.driver_profiles)
        self.pub = self.output.create_publisher(Float64MultiArray, self.output_topic, sensor_qos())
        self.hot = HotLoop(self)
        self.hot.create_subscription(
            Float64MultiArray, self.input_topic, self._on_command, sensor_qos(best_effort=True), raw=True
        )
        self.get_logger().info(
            f"torque guard up: {self.input_topic} -> {self.output_topic}, zero after "
            f"{1e3 * self.config.deadline:g} ms without a command"
        )

    def _on_command(self, data: bytes) -> None:
        try:
            why = beyond_limits(EffortCommand.from_cdr(data).effort)  # 7 finite values, within the joints' limits
        except ContractError as exc:
            why = str(exc)
        if why is not None:
            self.rejected += 1
            if self._log_rejected():
                self.get_logger().warn(f"command not forwarded: {why}{self._log_rejected.note()}")
            return
        self.pub.publish(data)
        self.forwarded += 1
        if self.guard.command(time.monotonic()) and self._log_back():
            self.get_logger().info(f"commands back: forwarding them again{self._log_back.note()}")

    def run(self) -> None:
        """Forward until shutdown; zero whenever the commands have gone stale."""
        while not self.stopping and self.context.ok():
            self.hot.spin_once(self.guard.wait(time.monotonic()))
            trips = self.guard.trips
            if self.guard.zero_due(time.monotonic()):
                self.pub.publish(self._zero)
                if self.guard.trips != trips and self._log_silence():  # a silence's first zero (logged after it)
                    silent = time.monotonic() - self.guard.last_command
                    self.get_logger().warn(
                        f"no command for {1e3 * silent:.1f} ms (deadline "
                        f"{1e3 * self.config.deadline:g} ms): zero torque commanded"
                        f"{self._log_silence.note()}"
                    )

    def request_stop(self, *_args) -> None:
        self.stopping = True
        self.hot.wake()

    def finish(self) -> None:
        """Zero last, acknowledged by the effort controller (or given up after 1 s); the output participant
        goes after it."""
        if self.output.context.ok():
            self.pub.publish(self._zero)
            self.pub.wait_for_all_acked(Duration(seconds=1.0))
        close_participant(self.output)
        self.get_logger().info(
            f"torque guard down: {self.forwarded} commands forwarded, {self.rejected} rejected, "
            f"{self.guard.trips} silences zeroed; zero torque commanded last"
        )


def main(args=None) -> int:
    prepare_node_process(__doc__, args)
    # our own SIGINT/SIGTERM: the context stays up until the last zero has gone out (rclpy's handler would
    # shut it down first, and a publish after that raises)
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    output = own_participant(OUTPUT_NODE, args)
    try:
        node = start_node(lambda: TorqueGuardNode(output), "bresa torque_guard", (ValueError,))
    except StartupError:
        close_participant(output)
        return 2
    except SystemExit:  # Ctrl-C while the node was built (start_node: exit 130)
        close_participant(output)
        raise
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, node.request_stop)
    run_node(node, node.hot, node.run, node.finish, node.thread_priority)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
