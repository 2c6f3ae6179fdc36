"""``ros2 run bresa_sim maze``: the MuJoCo maze at 1 kHz, standing in for the Franka driver.

Like the robot it takes joint torques on ``/joint_group_effort_controller/commands`` (gravity is added
here, as the driver adds it) and publishes ``/joint_states`` and the F/T wrench every tick.

The commands arrive on a hot loop (``bresa_msgs_py.hot_loop``) in the sim's own thread, with no
executor and no hand-over between threads on the 1 kHz path; reset, perturbation and parameters are
served by an executor on another thread.

- ``mode: realtime``: ticks paced on deadlines of the wall clock (wait on the command subscription,
  then spin the last 0.3 ms); each tick applies the newest command, and zero torque once none has come
  for ``command_timeout`` s (0: no check), as libfranka stops the arm when its controller falls silent.
- ``mode: lockstep``: tick k is stepped when the command answering state k arrives, in that command's
  callback, so the graph runs as fast as it can; ``/clock`` carries the simulated time for nodes and
  tools on sim time (the graph's controller and agent keep wall time: ``bresa_agent.graph.node_specs``). Without
  an answer for 0.5 s (no controller yet) the state is published again.

``profile: franka_ros2`` presents the interface of a Franka FR3 under franka_ros2 instead (``bresa_sim.driver_profiles``
says where each fact comes from): joint states ``fr3_joint1..7`` at 1 kHz on ``/franka/joint_states`` and
joint_state_publisher's 30 Hz merge on ``/joint_states``, franka_robot_state_broadcaster's best-effort external
wrench topics (frames ``base`` and ``fr3_link8``), and the effort input of JointGroupEffortController, which holds
the last command for ever (``command_timeout`` 0, and no other value is accepted).

The F/T reading is low-pass filtered like a real sensor's (parameter ``ft_time_constant``, s; the
training env's ``env.ft_time_constant`` has the same default: ``bresa_sim.maze.physics`` says why).

``/sim/reset`` (std_srvs/Trigger) puts the robot home with new sphere positions; a WrenchStamped on
``/sim/perturbation`` pushes the peg for ``perturbation_duration`` s, and ``push_force`` > 0 (N) pushes
it at random (``push_rate`` per s, each for ``push_duration`` s: ``bresa_sim.maze.physics.Pushes``). A
malformed command is rejected and logged; the last valid one stays applied. The simulated time never runs
backwards (a reset keeps the clock going).
"""

from __future__ import annotations

import os
import threading
import time

import numpy as np
import rclpy
from geometry_msgs.msg import WrenchStamped
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState as JointStateMsg
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from bresa_msgs_py import cdr
from bresa_msgs_py.contract import ContractError
from bresa_msgs_py.executor_thread import StartupError, prepare_node_process, run_node, start_node
from bresa_msgs_py.hot_loop import HotLoop
from bresa_msgs_py.parameters import declare, require_declared
from bresa_msgs_py.qos import clock_qos, event_qos, stream_qos
from bresa_msgs_py.realtime import check_priority
from bresa_msgs_py.robot import EffortCommand, Wrench
from bresa_msgs_py.stats import check_stats_path, write_stats
from bresa_msgs_py.throttle import Throttle
from bresa_msgs_py.topics import TopicNames
from bresa_sim import driver_profiles
from bresa_sim.maze import MazeLayout, MazePhysics, SimulationError
from bresa_sim.maze.physics import Pushes
from bresa_sim.sim_parameters import COMMAND_TIMEOUT, SIM_PARAMETERS

PERTURBATION_TOPIC = "/sim/perturbation"
RESET_SERVICE = "/sim/reset"
SPIN_MARGIN_S = 3e-4
"""Real-time mode: how long before a deadline the sim stops blocking and spins to it. A timed wait
overshoots its deadline, more under load."""
SPIN_MARGIN_FIFO_S = 1e-4
"""The same under SCHED_FIFO (``thread_priority``), where a wait's wake-up is not delayed by other work.
The spin holds a core that the agent's process needs: this shorter margin keeps the period about as
close to 1 ms as the longer one, with a lower reflex latency at the agent
(``bresa bench graph``, real-time phase, prints both)."""
WRENCH_FRAME = "world"
"""The frame_id of the F/T wrench: world axes at the sensor (``MazePhysics.ft_wrench``)."""


class SimNode(Node):
    def __init__(self) -> None:
        super().__init__("bresa_sim")

        def p(name, **default):  # a row of the sim's table, declared with its descriptor and checked
            return declare(self, SIM_PARAMETERS[name], **default)

        self.mode = p("mode")
        layout = MazeLayout.load(p("layout"))
        self.rng = np.random.default_rng(int(p("seed")))
        self.randomize = bool(p("randomize_spheres"))
        self.perturbation_duration = float(p("perturbation_duration"))
        self.pushes = Pushes(*(float(p(f"push_{name}")) for name in ("force", "rate", "duration")))
        """Random pushes on the peg (``push_force`` 0: none), as the training env's ``env.push_*``."""
        self.profile = driver_profiles.profile(p("profile"))
        """The driver's interface the sim presents (``bresa_sim.driver_profiles``: ``bresa`` or ``franka_ros2``)."""
        self.command_timeout = float(
            p("command_timeout", default=0.0 if self.profile.holds_last_command else COMMAND_TIMEOUT)
        )
        driver_profiles.check_command_timeout(self.profile, self.command_timeout)
        self.stats_path = p("stats_path")
        check_stats_path(self.stats_path)
        self.thread_priority = check_priority(p("thread_priority"))
        """SCHED_FIFO priority of the sim loop's thread (0: the default scheduler; ``bresa_msgs_py.realtime``)."""
        self.topics = TopicNames.declare(self)
        for key in self.profile.fixed_topics:
            if getattr(self.topics, key) != getattr(TopicNames(), key):
                raise ValueError(
                    f"profile {self.profile.name} names the driver's topics itself: topics.{key} "
                    f"cannot be set (remap with -r instead)"
                )
        self.physics = MazePhysics(layout, ft_time_constant=float(p("ft_time_constant")))
        require_declared(self)  # a misspelt parameter is an error, not the default
        self.dt = float(self.physics.model.opt.timestep)
        self._reset_physics()
        self.tau = np.zeros(7)
        self._commanded_at = time.perf_counter()
        self._reset_requested = threading.Event()
        self.time_offset = 0.0
        self.ticks = 0
        self._published_at = 0.0
        self._answered = True
        self._last_step = 0.0
        self.latencies: list[float] = []
        self.periods: list[float] = []
        self.rejected = 0
        self.commands: list[tuple[int, float]] = []
        """(wall-clock ns, max |tau| Nm) of each command taken, with ``stats_path`` (the effort controller's input)."""
        self._log_rejected = Throttle(1.0)
        self._log_unanswered = Throttle(5.0)
        prof = self.profile
        self.pub_state = self.create_publisher(
            JointStateMsg, prof.joint_states or self.topics.joint_states, stream_qos(**vars(prof.joint_states_qos))
        )
        self.pub_merged = (
            self.create_publisher(JointStateMsg, prof.merged_joint_states, stream_qos(**vars(prof.merged_qos)))
            if prof.merged_joint_states
            else None
        )
        self._merged_every = driver_profiles.merged_every(prof, self.dt)
        self._merged_next_ns, self._merged_tick = 0, -1
        wrenches = prof.wrenches or (driver_profiles.WrenchStream(self.topics.wrench, WRENCH_FRAME),)
        # the 1 kHz messages go out serialized (``bresa_msgs_py.cdr``): rclpy's conversion of Python
        # messages cost more than writing the bytes from a template
        self.pub_wrenches = [
            (
                self.create_publisher(WrenchStamped, w.topic, stream_qos(**vars(prof.wrench_qos))),
                cdr.WrenchTemplate(w.frame_id),
                w.flange_axes,
            )
            for w in wrenches
        ]
        self._state_cdr = cdr.JointStateTemplate(prof.joint_names)
        self._flange_wrench = np.zeros(6)
        self.pub_clock = (
            self.create_publisher(Clock, self.topics.clock, clock_qos()) if self.mode == "lockstep" else None
        )
        # the commands on the hot loop (the sim's own thread); perturbation and reset on the executor thread
        self.hot = HotLoop(self)
        self.hot.create_subscription(
            Float64MultiArray,
            prof.effort_commands or self.topics.effort_commands,
            self._on_command,
            stream_qos(**vars(prof.command_qos)),
            raw=True,
        )
        self.create_subscription(WrenchStamped, PERTURBATION_TOPIC, self._on_perturbation, event_qos())
        self.create_service(Trigger, RESET_SERVICE, self._on_reset)
        held = (
            "the last command held for ever"
            if self.command_timeout == 0
            else f"zero torque after {self.command_timeout:g} s without a command"
        )
        self.get_logger().info(f"maze sim up: {self.mode} at {1 / self.dt:.0f} Hz, profile {prof.name}, {held}")

    # -- the commands (the sim's thread: hot loop) ------------------------------------------------
    def _on_command(self, data: bytes) -> None:
        try:
            effort = EffortCommand.from_cdr(data).effort
        except ContractError as exc:
            self.rejected += 1
            if self._log_rejected():  # once a second (rclpy's own throttle costs a tick's share on every call)
                self.get_logger().warn(
                    f"effort command rejected, holding the last one: {exc}{self._log_rejected.note()}"
                )
            return
        self.tau = np.array(effort)
        self._commanded_at = time.perf_counter()
        if self.stats_path:  # when each command came and its largest torque (the torque guard's tests)
            self.commands.append((time.time_ns(), float(np.abs(self.tau).max())))
        if not self._answered:
            self.latencies.append(time.perf_counter() - self._published_at)
            self._answered = True
        if self.mode == "lockstep":
            self._lockstep_tick()

    def _lockstep_tick(self) -> None:
        self._step()
        now = time.perf_counter()
        if self._last_step:
            self.periods.append(now - self._last_step)
        self._last_step = now
        self._publish()

    def _between_commands(self) -> None:
        """Lockstep, after each wake-up of the hot loop: a requested reset (then its state), or the last
        state again when nobody has answered it for 0.5 s (no controller yet)."""
        if self._reset_requested.is_set():
            self._step()  # performs the reset
            self._publish()
        elif not self._answered and time.perf_counter() - self._published_at > 0.5:
            if self._log_unanswered():
                self.get_logger().info(
                    f"no command for state {self.ticks} for 0.5 s (is a controller up?): "
                    f"publishing it again{self._log_unanswered.note()}"
                )
            self._publish()

    # -- callbacks (executor thread) --------------------------------------------------------------

    def _on_perturbation(self, msg) -> None:
        try:
            w = Wrench.from_msg(msg)
            self.physics.apply_wrench(np.concatenate([w.force, w.torque]), self.perturbation_duration)
            self.get_logger().info(f"perturbation {np.round(w.force, 2).tolist()} N for {self.perturbation_duration} s")
        except (ContractError, ValueError) as exc:
            self.get_logger().warn(f"perturbation rejected: {exc}")

    def _on_reset(self, request, response):
        self._reset_requested.set()  # the sim's thread resets, at its next tick or wake-up
        self.hot.wake()
        deadline = time.monotonic() + 5.0
        while self._reset_requested.is_set() and time.monotonic() < deadline:
            time.sleep(0.001)
        response.success = not self._reset_requested.is_set()
        response.message = "home, spheres placed" if response.success else "the sim loop did not answer"
        return response

    # -- the sim loop (the sim's thread) -----------------------------------------------------------
    def _reset_physics(self) -> None:
        spheres = (
            self.physics.layout.sphere_positions(self.rng, avoid=self.physics.layout.start, clearance=0.03)
            if self.randomize
            else None
        )
        self.physics.reset(spheres=spheres)
        if self.pushes.force > 0:
            self.physics.start_pushes(self.pushes, self.rng)

    @property
    def sim_time(self) -> float:
        return self.time_offset + self.physics.time

    def _publish(self) -> None:
        ns = int(round(self.sim_time * 1e9)) if self.mode == "lockstep" else self.get_clock().now().nanoseconds
        p = self.physics  # (its state is finite: an unstable step resets it)
        wrench = p.ft_wrench()
        for pub, template, flange_axes in self.pub_wrenches:
            if flange_axes:  # K_F_ext_hat_K: the same wrench in the flange's axes (the tip's: no rotation between)
                R = p.ee_rotation()
                self._flange_wrench[:3], self._flange_wrench[3:] = R.T @ wrench[:3], R.T @ wrench[3:]
                pub.publish(template.encode(ns, self._flange_wrench))
            else:
                pub.publish(template.encode(ns, wrench))
        self._published_at = time.perf_counter()
        self._answered = False
        self.pub_state.publish(self._state_cdr.encode(ns, p.q, p.dq, self.tau))
        if self._merged_every:  # joint_state_publisher: on its own timer (lockstep: every n-th tick), its own stamp
            if self.mode == "lockstep":
                if self.ticks % self._merged_every == 0 and self.ticks != self._merged_tick:  # (not a re-publish)
                    self._merged_tick = self.ticks
                    self.pub_merged.publish(self._state_cdr.encode(ns, p.q, p.dq, self.tau))
            elif ns >= self._merged_next_ns:
                period = int(1e9 / self.profile.merged_rate)
                self._merged_next_ns = max(self._merged_next_ns + period, ns)
                self.pub_merged.publish(self._state_cdr.encode(ns, p.q, p.dq, self.tau))
        if self.pub_clock is not None:  # last: the controller's tick needs the other two, not the clock
            self.pub_clock.publish(cdr.clock(ns))

    def _step(self) -> None:
        if self._reset_requested.is_set():
            self.time_offset += self.physics.time
            self._reset_physics()
            self.tau = np.zeros(7)
            self._reset_requested.clear()
            return
        try:
            self.physics.step(self.tau)
        except SimulationError as exc:
            self.get_logger().error(f"{exc}; resetting")
            self.time_offset += self.physics.time
            self._reset_physics()
        self.ticks += 1

    def run(self) -> None:
        """Tick until shutdown. Lockstep: wait for commands (``_on_command`` steps). Real time: on
        deadlines, taking the commands as they arrive while waiting for the next one."""
        if self.mode == "lockstep":
            self._publish()  # state 0, which the controller's first command answers
            self.hot.spin(after_wait=self._between_commands)
            return
        margin = SPIN_MARGIN_FIFO_S if os.sched_getscheduler(0) == os.SCHED_FIFO else SPIN_MARGIN_S
        last = time.perf_counter()
        next_tick = last
        while rclpy.ok():
            self._publish()
            next_tick += self.dt
            # block on the command subscription until ``margin`` before the deadline, then spin to it,
            # yielding the GIL to the executor thread
            while (remaining := next_tick - time.perf_counter()) > margin:
                self.hot.spin_once(remaining - margin)
            while time.perf_counter() < next_tick:
                time.sleep(0)
            # and always take what has come by the deadline: a tick whose publishing ran late skips the wait
            # above (on a loaded machine most ticks did, and the sim kept applying a stale torque)
            self.hot.spin_once(0.0)
            if next_tick < time.perf_counter() - 0.05:  # fell far behind (suspended): re-anchor
                next_tick = time.perf_counter()
            self._watch_commands()
            self._step()
            now = time.perf_counter()
            self.periods.append(now - last)
            last = now

    def _watch_commands(self) -> None:
        """Real time: zero torque once no command has come for ``command_timeout`` (the controller gone)."""
        silent = time.perf_counter() - self._commanded_at
        if self.command_timeout > 0 and silent > self.command_timeout and self.tau.any():
            self.tau = np.zeros(7)
            self.get_logger().warn(
                f"no effort command for {1e3 * silent:.0f} ms (beyond command_timeout "
                f"{1e3 * self.command_timeout:.0f} ms): zero torque until the next one"
            )

    def write_stats(self) -> None:
        write_stats(
            self.stats_path,
            {
                "mode": self.mode,
                "ticks": self.ticks,
                "periods_s": self.periods[-200_000:],
                "latencies_s": self.latencies[-200_000:],
                "rejected": self.rejected,
                "commands": self.commands[-200_000:],
            },
        )


def main(args=None) -> int:
    prepare_node_process(__doc__, args)
    rclpy.init(args=args)
    try:
        node = start_node(SimNode, "bresa sim maze", (ValueError, FileNotFoundError))
    except StartupError:
        return 2
    # the commands in this thread; reset, perturbation and parameters on the executor's
    run_node(node, node.hot, node.run, node.write_stats, node.thread_priority)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
