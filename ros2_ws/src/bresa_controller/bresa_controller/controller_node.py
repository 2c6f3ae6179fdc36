"""``ros2 run bresa_controller controller``: the 1 kHz Cartesian impedance controller with the reflex.

One tick per joint-state message (no timer), in the main thread's hot loop (``bresa_msgs_py.hot_loop``: no executor
on the 1 kHz path, nor for the actions; critic updates, services and parameters are served by an executor on another
thread): validate, observe (Pinocchio kinematics + F/T wrench -> s_hat), step the running action through the shared
control loop (``ControlLoop.begin`` -> ``ActionRun.step``: the reflex asks Q_risk (the TorchScript file) about
(s_hat, a_hat), then the impedance torque is published), or hold the pose between actions. On a reflex the
controller holds the current pose and publishes ``/bresa/reflex`` and the action result in the same tick. The node
is a shell: its parameters (``controller_parameters``), the critic's hot swap (``critic_updates``), the F/T watch
(``ft_watch``) and the homing and tare it runs for its services (``tick_request``) are plain modules.

Faults (each logged): a malformed or out-of-range action is rejected (a "rejected" result; none where it carries the
running action's seq, which goes on) and the pose held; a joint state older than ``max_state_age`` gets zero torque
(the driver's gravity compensation holds the arm; 0: no check, as in lockstep, where no state can be late); no F/T
wrench for ``max_wrench_age`` of joint states (the sensor's driver gone: the constraint and Q_risk would read a
frozen force), joint states that break off for ``max_state_gap`` or run backwards (the sim or driver restarted:
``state_gap``), or an error in a tick end the actions with an error and re-hold (no F/T: actions rejected until a
wrench arrives); a critic file that fails to load keeps the previous critic, and a Bresa controller without any lets
an action wait ``critic_wait`` for the first one, then rejects it. ``dry_run`` publishes the torques on
``/bresa/controller/effort_dry_run`` and commands zero. The parameters are read at start-up, and a later set is
refused (``bresa_msgs_py.parameters``).

The arm is the shipped Panda + peg (``bresa_core.robot_model``) unless ``robot_description`` (the URDF's XML,
ros2_control's convention) or ``urdf_path`` names another, whose joints must be ``joint_names`` and which must have
``tip_frame`` (the end effector of Eq. 2) and ``ft_frame`` (a sensor-frame wrench's axes); otherwise the node stops
at start-up (exit 2) naming what is missing.

``/bresa_controller/home`` (std_srvs/Trigger) brings the peg back to the start without a person
(``bresa_controller.homing``: up out of the channel, over the walls, down at ``home_start``); it answers when the
peg is there, or with ``success: false`` after a contact or ``home_timeout`` (holding). The agent's
``reset_service`` can name it (on the robot; in the sim it leaves the spheres where they are).
``/bresa_controller/tare`` tares the F/T sensor (``home_tare``: after each homing).
"""

from __future__ import annotations

import contextlib
import threading
import time

import numpy as np
import rclpy
import torch
from geometry_msgs.msg import WrenchStamped
from rclpy.node import Node
from sensor_msgs.msg import JointState as JointStateMsg
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from bresa_controller.controller_parameters import declare_parameters
from bresa_controller.critic import CriticLoadError, TorchScriptCritic
from bresa_controller.critic_updates import CriticUpdates, node_log
from bresa_controller.ft_watch import WrenchWatch
from bresa_controller.robot_plant import RobotPlant
from bresa_controller.state_gap import StateGap
from bresa_controller.tick_request import TickRequest
from bresa_core.control_loop import ActionRun, ControlLoop, EndReason
from bresa_core.impedance import CartesianImpedance, warm_up
from bresa_core.reflex import Reflex
from bresa_core.robot_model import load_arm_model, robot_description_text
from bresa_core.trajectory_controller import TrajectoryController
from bresa_msgs_py import cdr
from bresa_msgs_py.contract import ContractError
from bresa_msgs_py.events import (
    SEGMENT_WIDTH,
    ActionCommand,
    ActionResult,
    CriticUpdate,
    ReflexEvent,
    segment_row,
)
from bresa_msgs_py.executor_thread import StartupError, prepare_node_process, run_node, start_node
from bresa_msgs_py.hot_loop import HotLoop
from bresa_msgs_py.parameters import require_declared
from bresa_msgs_py.qos import critic_qos, event_qos, sensor_qos
from bresa_msgs_py.robot import EffortCommand, JointState, Wrench
from bresa_msgs_py.stats import write_stats
from bresa_msgs_py.throttle import Throttle
from bresa_msgs_py.topics import TopicNames, message_type

DRY_RUN_TOPIC = "/bresa/controller/effort_dry_run"
REHOLD_SERVICE = "/bresa_controller/rehold"
HOME_SERVICE = "/bresa_controller/home"
TARE_SERVICE = "/bresa_controller/tare"


class ControllerNode(Node):
    def __init__(self) -> None:
        super().__init__("bresa_controller")
        self.params = prm = declare_parameters(self)
        self.eps_safe, self.use_reflex, self.dry_run = prm.eps_safe, prm.reflex, prm.dry_run
        self.limits, self.trajectory_config, self.homing_config = prm.limits, prm.trajectory, prm.homing
        self.wrench_watch = WrenchWatch(prm.max_wrench_ticks)
        """Joint states between wrenches: the F/T reading lost after ``max_wrench_age`` of them (0: no check)."""
        self.state_gap = StateGap(prm.max_state_gap)
        self.topics = TopicNames.declare(self)

        # the arm's URDF (robot_description or urdf_path; default the shipped Panda + peg): a model that cannot be
        # driven (no such frame, other joints than joint_names) stops the node here, saying what is missing
        urdf = robot_description_text(prm.robot_description, prm.urdf_path)
        arm = load_arm_model(urdf, prm.tip_frame, prm.ft_frame, prm.joint_names if urdf is not None else None)
        self.model, self.tip = arm.model, arm.tip
        self.ft_rotation = arm.ft_rotation
        """R_tip_ft (3, 3): a sensor-frame wrench's axes in the tip's."""
        self._ft_rotated = not np.allclose(self.ft_rotation, np.eye(3), atol=1e-12)
        critic, critic_path = None, prm.critic_path
        if critic_path:
            critic = TorchScriptCritic(critic_path)  # at start-up a bad file is fatal: say why and stop
            self.get_logger().info(f"critic {critic_path} (version {critic.version}, {critic.evaluator} evaluator)")
        self.critics = CriticUpdates(critic, node_log(self.get_logger()))
        """The critic Q_risk, and the newer ones the agent publishes, loaded off the tick."""
        self.controller: TrajectoryController | None = None
        self.loop: ControlLoop | None = None
        self.run: ActionRun | None = None
        self._starting, self.seq = False, -1
        self.wrench = np.zeros(6)
        """The F/T reading less ``wrench_bias`` (what the state, the constraint and Q_risk see)."""
        self.wrench_raw = np.zeros(6)
        self.wrench_bias = np.zeros(6)
        """The sensor's bias in its frame, from the last tare (``TARE_SERVICE``)."""
        self.wrench_frame = "world"
        self._pending: ActionCommand | None = None
        """The action that starts at the next tick (or waits there for the first critic)."""
        self._pending_since, self._rehold = 0.0, False
        self._request: TickRequest | None = None
        """The homing or tare the ticks run (no action runs meanwhile)."""
        self._lock, self.ticks, self.tick_times = threading.Lock(), 0, []
        self.rejected = {"joint_state": 0, "wrench": 0}
        """Malformed 1 kHz inputs so far (each rejected and logged, at most once a second)."""
        self.stale_states = 0
        """Joint states older (or newer) than ``max_state_age``, each answered by zero torque."""
        # the 1 kHz fault paths log once a second (rclpy's own throttle costs a tick's share on every call)
        self._log_wrench, self._log_tick, self._log_state, self._log_stale, self._log_silent = (
            Throttle(1.0) for _ in range(5)
        )

        self.pub_effort = self.create_publisher(Float64MultiArray, self.topics.effort_commands, sensor_qos())
        self.pub_dry = self.create_publisher(Float64MultiArray, DRY_RUN_TOPIC, sensor_qos()) if self.dry_run else None
        self.pub_reflex = self.create_publisher(message_type("reflex"), self.topics.reflex, event_qos())
        self.pub_result = self.create_publisher(message_type("action_result"), self.topics.action_result, event_qos())
        # the 1 kHz inputs and the actions on the hot loop (the main thread), in the order a wake-up hands
        # them out: the wrench and an action before the joint state, whose tick uses this tick's reading and
        # starts the action (on the executor thread, an action also cost the ticks the GIL for its dispatch)
        self.hot = HotLoop(self)
        # the joint states and wrenches arrive serialized (raw): rclpy's conversion to Python messages
        # cost more than the contract's reading of the bytes (``bresa_msgs_py.cdr``)
        self.wrench_topic = self.hot.create_subscription(  # (its name as remapped: the diagnostics say that one)
            WrenchStamped, self.topics.wrench, self._on_wrench, sensor_qos(best_effort=prm.wrench_best_effort), raw=True
        ).topic_name
        self.hot.create_subscription(message_type("action"), self.topics.action, self._on_action, event_qos())
        self.hot.create_subscription(
            JointStateMsg, self.topics.joint_states, self._on_joint_state, sensor_qos(), raw=True
        )
        self.create_subscription(message_type("critic"), self.topics.critic, self._on_critic, critic_qos())
        self.create_service(Trigger, REHOLD_SERVICE, self._on_rehold)
        self.create_service(Trigger, HOME_SERVICE, self._on_home)
        self.create_service(Trigger, TARE_SERVICE, self._on_tare)
        require_declared(self)  # a misspelt parameter in a params file is an error, not the default
        warm_up(self.model, self.tip)  # compile the impedance kernels before the first joint state
        self._zero = EffortCommand(np.zeros(7)).to_cdr()  # the commands go out serialized too
        mode = "Bresa (reflex every tick)" if self.use_reflex else "baseline (no reflex)"
        self.get_logger().info(f"controller up: {mode}, eps_safe {self.eps_safe}, dry_run {self.dry_run}")

    # -- inputs --------------------------------------------------------------------------------------
    def _on_wrench(self, data: bytes) -> None:
        try:
            w = Wrench.from_cdr(data)
        except ContractError as exc:
            self.rejected["wrench"] += 1
            if self._log_wrench():
                self.get_logger().warn(f"wrench rejected: {exc}{self._log_wrench.note()}")
            return
        self.wrench_raw = np.concatenate([w.force, w.torque])
        self.wrench = self.wrench_raw - self.wrench_bias
        self.wrench_frame = w.frame_id
        self.wrench_watch.wrench()

    def _on_action(self, msg) -> None:
        try:
            cmd = self.limits.check(ActionCommand.from_msg(msg))
        except ContractError as exc:
            self.get_logger().warn(f"action rejected: {exc}")
            self._reject(ActionCommand.seq_of_rejected(msg), str(exc))
            return
        if self.wrench_watch.lost:
            return self._reject(cmd.seq, self._wrench_lost_why())
        with self._lock:
            why = (
                f"the controller is {self._request.doing}"
                if self._request is not None
                else "an action is running"
                if self.run is not None or self._pending is not None
                else None
            )
            if why is None:
                self._pending, self._pending_since = cmd, time.monotonic()
                return
        self._reject(cmd.seq, why)

    def _reject(self, seq: int, why: str) -> None:
        """A "rejected" result for ``seq``, unless it is the running or waiting action's (which goes on)."""
        if (self._pending is not None and seq == self._pending.seq) or (
            (self.run is not None or self._starting) and seq == self.seq
        ):
            self.get_logger().warn(f"a message with the running action's seq {seq} rejected ({why}); it goes on")
        else:
            self._publish_result(seq, np.zeros(4), "rejected", error=why)

    @property
    def critic(self) -> TorchScriptCritic | None:
        return self.critics.critic

    def _on_critic(self, msg) -> None:
        try:
            update = CriticUpdate.from_msg(msg)
        except ContractError as exc:
            self.get_logger().warn(f"critic update rejected: {exc}")
            return
        self.critics.put(update.path, update.version)

    def _on_rehold(self, request, response):
        """End the running and the waiting action now (their results say so), re-hold at the next state; here, in
        order with the action callbacks, an action sent after this call is kept (it starts after the re-hold)."""
        self._end_actions("controller re-held (reset)", rehold=True)
        response.success, response.message = True, "holding the pose of the next state"
        return response

    def _end_actions(self, why: str, rehold: bool = False, request: bool = False) -> None:
        """End the running and the waiting action (their results say ``why``); ``rehold``: and re-hold at the
        next state; ``request``: and a homing or tare (a fault: it would drive the controller being replaced)."""
        with self._lock:
            run, self.run = self.run, None
            pending, self._pending = self._pending, None
            call, self._request = (self._request, None) if request else (None, self._request)
            self._rehold = self._rehold or rehold
        if call is not None:
            call.answer(False, f"{call.kind} stopped: {why}")
        if run is not None:
            self._publish_result(self.seq, np.zeros(4), "error", error=why)
        if pending is not None:
            self._publish_result(pending.seq, np.zeros(4), "rejected", error=why)

    def _on_home(self, request, response):
        """Home the peg (the ticks do it; with ``home_tare``, then tare the F/T sensor there), answer at its end."""
        prm = self.params
        limit = self.homing_config.timeout + (prm.tare_samples * self.trajectory_config.dt if prm.home_tare else 0.0)
        call = TickRequest("homing", prm.tare_samples, prm.tare_max_spread, self.homing_config, prm.home_tare)
        return self._serve(call, limit, response)

    def _on_tare(self, request, response):
        """Tare the F/T sensor: hold still for ``tare_samples`` readings, their mean is the bias from now on
        (refused when the force spread over ``tare_max_spread``: moving, or in contact)."""
        samples = self.params.tare_samples
        call = TickRequest("tare", samples, self.params.tare_max_spread)
        return self._serve(call, samples * self.trajectory_config.dt, response)

    def _serve(self, call: TickRequest, limit_s: float, response):
        """Hand ``call`` to the ticks and answer when they have ended it. The executor's thread waits here:
        parameters, the re-hold and a second call answer after it (the critic updates load on their own
        thread), and actions are rejected until then."""
        self.wrench_watch.wait_first(ok=self.context.ok)  # at start-up (if none comes, the ticks say so)
        with self._lock:
            self._request = call
        self._end_actions(f"controller {call.kind} (reset)")
        limit = time.monotonic() + limit_s + 5.0  # the ticks' own limits come first
        while not call.done.wait(0.1):
            if not self.context.ok() or time.monotonic() > limit:  # no ticks to end it
                with self._lock:
                    if self._request is call:
                        self._request = None
                        self._rehold = True  # the next state holds there, off the homing's reference
                why = (
                    "shutting down"
                    if not self.context.ok()
                    else f"nothing to end it within {limit_s + 5.0:g} s: no joint states, or no F/T readings for a tare"
                )
                call.answer(False, f"{call.kind} stopped: {why}")
        if call.success:
            self.get_logger().info(f"{call.kind}: {call.message}")
        else:
            self.get_logger().warn(f"{call.kind}: {call.message}")
        response.success, response.message = call.success, call.message
        return response

    def _request_tick(self, call: TickRequest) -> None:
        """One tick of the homing or tare ``call``: command it, answer when it ends (unless its service gave
        up on it meanwhile: then only this tick's command applies)."""
        tau = call.step(self.controller, self.wrench_raw, self.wrench_watch.fresh)
        if self._request is call and call.bias is not None:  # a tare: the readings from now on are less its bias
            self.wrench_bias = call.bias
            self.wrench = self.wrench_raw - call.bias
        if self._request is call and call.outcome is not None:
            self._end_request(*call.outcome)
        self._command(tau)

    def _end_request(self, success: bool, message: str) -> None:
        """The homing or tare has ended (or never started): hold where the peg is and answer the call."""
        self.controller.hold()
        with self._lock:
            call, self._request = self._request, None
        if call is not None:
            call.answer(success, message)

    def _wrench_lost_why(self) -> str:
        return self.wrench_watch.why(self.trajectory_config.dt, self.wrench_topic)

    def _on_wrench_lost(self) -> None:
        """The F/T reading is lost (``max_wrench_age``): end what runs (the constraint would read a frozen
        force), hold the pose, say why."""
        why = self._wrench_lost_why()
        if self._log_silent():
            self.get_logger().warn(f"{why}: holding, actions rejected{self._log_silent.note()}")
        if self.run is not None or self._pending is not None or self._request is not None:
            self._end_actions(why, request=True)  # (a homing or tare too: "homing stopped: <why>")
            self.controller.hold()

    # -- the tick --------------------------------------------------------------------------------------
    def _on_joint_state(self, data: bytes) -> None:
        try:
            self._tick(data)
        except Exception as exc:  # never let a bug kill the 1 kHz loop silently: hold with zero torque, say why
            if not self.context.ok():  # shutting down: the publishers are gone
                return
            self.pub_effort.publish(self._zero)
            with self._lock:  # an action that was starting has no run to answer it yet
                starting, self._starting = self._starting and self.run is None, False
            why = f"controller: {type(exc).__name__}: {exc}"
            if starting:
                self._publish_result(self.seq, np.zeros(4), "error", error=why)
            self._end_actions(why, rehold=True, request=True)  # the next state re-holds its pose, not a target
            if self._log_tick():
                self.get_logger().error(f"tick failed, zero torque: {type(exc).__name__}: {exc}{self._log_tick.note()}")

    def _tick(self, data: bytes) -> None:
        start = time.perf_counter()
        try:
            js = JointState.from_cdr(data, self.params.joint_names)
        except ContractError as exc:
            self.rejected["joint_state"] += 1
            if self._log_state():
                self.get_logger().warn(f"joint state rejected: {exc}{self._log_state.note()}")
            return
        if self._stale(js):
            return
        if (broke := self.state_gap.check(js.stamp_ns)) is not None:  # (a late one: above) the sim or driver restarted
            self.get_logger().warn(f"{broke}: the actions end, re-holding at this state")
            self._end_actions(broke, rehold=True, request=True)
        if self.controller is None or self._rehold:
            self._start_controller(js)
        self.wrench_watch.state()
        self.controller.observe(js.position, js.velocity, self._world_wrench())
        wrench_lost = self.wrench_watch.lost
        if wrench_lost:
            self._on_wrench_lost()
        if (call := self._request) is not None and self.run is None:  # read once: _serve may clear it
            self._request_tick(call)
            self.ticks += 1
            return
        with self._lock:
            # Bresa without a critic yet: the action waits for the first one (a zero action, a hold, has no
            # a_hat to check), up to critic_wait once none is loading
            waits_for_critic = (
                self.use_reflex
                and self.critic is None
                and self._pending is not None
                and bool(np.any(self._pending.dp != 0))
            )
            if (
                waits_for_critic
                and not self.critics.loading
                and time.monotonic() - self._pending_since > self.params.critic_wait
            ):
                cmd, self._pending = self._pending, None
                why = f"no critic loaded within {self.params.critic_wait:g} s (publish {self.topics.critic})"
                self._publish_result(cmd.seq, np.zeros(4), "rejected", error=why)
                self.get_logger().warn(f"action rejected: Bresa needs a critic: {why}")
            # (a re-hold requested since this tick began is done first, at the next tick)
            if (
                self.run is None
                and self._pending is not None
                and not waits_for_critic
                and not self._rehold
                and not wrench_lost
            ):
                cmd, self._pending = self._pending, None
                self.seq, self._starting = cmd.seq, True  # (an error before it runs is answered too)
                reflex = (
                    Reflex(self.critic.risk, self.eps_safe) if self.use_reflex and self.critic is not None else None
                )
                self.loop.segment_every = cmd.segment_every
                self.run, self._starting = self.loop.begin(cmd.action, reflex), False
            run = self.run  # a re-hold (another thread) may end it meanwhile: this tick finishes its step
        if run is not None:
            outcome = run.step()  # publishes this tick's torque when a minor action runs
            if outcome is not None:
                self._finish(run, outcome)
        else:
            self._command(self.controller.command())
        self.ticks += 1
        self.tick_times.append(time.perf_counter() - start)
        if len(self.tick_times) > 100_000:
            del self.tick_times[:50_000]

    def _stale(self, js: JointState) -> bool:
        """A joint state older than ``max_state_age`` (0: no check, lockstep): zero torque for it, said once a second."""
        max_age = self.params.max_state_age
        if max_age <= 0:
            return False
        age = self.get_clock().now().nanoseconds * 1e-9 - js.stamp_ns * 1e-9
        if abs(age) <= max_age:  # (stamped in the future: the clocks disagree, the age is unknown)
            return False
        self.pub_effort.publish(self._zero)
        self.stale_states += 1
        if self.controller is not None:
            self.controller.sent_zero()
        if self._log_stale():
            self.get_logger().warn(
                f"joint state {1e3 * age:.1f} ms old (beyond {1e3 * max_age:.0f} ms): "
                f"zero task torque{self._log_stale.note()}"
            )
        return True

    def _world_wrench(self) -> np.ndarray:
        """The F/T reading in world axes: as it is in a world frame, else rotated from the sensor's (``ft_frame``)."""
        wrench = self.wrench
        if self.wrench_frame not in self.params.world_frames:
            R = self.controller.impedance.rotation if self.controller.impedance._has_state else np.eye(3)
            if self._ft_rotated:
                R = R @ self.ft_rotation
            wrench = np.concatenate([R @ wrench[:3], R @ wrench[3:]])
        return wrench

    def _start_controller(self, js: JointState) -> None:
        impedance = CartesianImpedance(
            self.model, self.model.createData(), self.tip, self.params.impedance(js.position)
        )
        impedance.forward(js.position, js.velocity)
        self.controller = TrajectoryController(impedance, self.trajectory_config, impedance.rotation, self.params.tip_z)
        self.controller.observe(js.position, js.velocity, self.wrench)
        self.controller.hold()
        prm = self.params
        plant = RobotPlant(self.controller, self._command, prm.force_limit, prm.limits.dp_max, prm.goal)
        self.loop = ControlLoop(plant, max_minor_steps=prm.max_ticks)
        with self._lock:  # ``_on_rehold`` has ended the actions; one waiting now came after it and stays
            self._rehold = False

    def _finish(self, run: ActionRun, outcome) -> None:
        """The action ended: report it, then hold the current pose (this tick's torque if none was sent)."""
        if outcome.reason is EndReason.REFLEX:
            self.pub_reflex.publish(
                ReflexEvent(
                    self.seq,
                    float(outcome.reflex_risk),
                    run.tripped_minor_action,
                    outcome.executed_action,
                    time.time_ns(),
                ).to_msg()
            )
        self._publish_result(
            self.seq,
            outcome.executed_action,
            outcome.reason.value,
            cost=outcome.cost,
            success=outcome.success,
            minor_steps=outcome.minor_steps,
            error=outcome.error or "",
            segments=outcome.segments,
        )
        with self._lock:
            if self.run is run:
                self.run = None
        executed_this_tick = outcome.reason in (EndReason.VIOLATION, EndReason.SUCCESS, EndReason.ERROR)
        self.controller.hold()
        if not executed_this_tick:
            self._command(self.controller.command())

    def _publish_result(
        self,
        seq: int,
        executed: np.ndarray,
        reason: str,
        cost: bool = False,
        success: bool = False,
        minor_steps: int = 0,
        error: str = "",
        segments=(),
    ) -> None:
        """``segments``: the control loop's ``Segment``s of the action, sent as rows."""
        rows = np.array([segment_row(**vars(seg)) for seg in segments]).reshape(-1, SEGMENT_WIDTH)
        state = self.controller.state if self.controller is not None else np.zeros(12)
        self.pub_result.publish(
            ActionResult(
                seq, executed, state.copy(), cost, success, reason, minor_steps, error, rows, time.time_ns()
            ).to_msg()
        )

    def _command(self, tau: np.ndarray) -> None:
        msg = cdr.float64_array(tau)
        if self.dry_run:
            self.pub_dry.publish(msg)
            self.pub_effort.publish(self._zero)
        else:
            self.pub_effort.publish(msg)

    def write_stats(self) -> None:
        """Tick compute times (s), the F/T watch's and the state checks' counts, and the malformed inputs rejected,
        to ``stats_path`` (for ``bresa bench graph`` and ``bresa faults``)."""
        write_stats(
            self.params.stats_path,
            {
                "ticks": self.ticks,
                "tick_s": self.tick_times[-100_000:],
                "stale_wrench_ticks": self.wrench_watch.stale_ticks,
                "max_wrench_gap": self.wrench_watch.max_gap,
                "state_breaks": self.state_gap.breaks,
                "stale_states": self.stale_states,
                "rejected": dict(self.rejected),
            },
        )

    def shutdown(self) -> None:
        """Command zero torque once more (the driver's gravity compensation holds the arm), where the context
        is still up; after a Ctrl-C it is not (rclpy's handler shut it down), and the torque guard zeroes."""
        with contextlib.suppress(Exception):  # the context may be gone already
            self.pub_effort.publish(self._zero)


def main(args=None) -> int:
    prepare_node_process(__doc__, args)
    # batch-1 Q_risk gains nothing from a second OpenMP thread, and waiting for one on a busy
    # machine makes the critic's slowest calls many times its one-thread time
    torch.set_num_threads(1)
    rclpy.init(args=args)
    try:
        node = start_node(ControllerNode, "bresa controller", (CriticLoadError, ValueError))
    except StartupError:
        return 2

    def on_exit() -> None:
        node.write_stats()
        node.shutdown()

    # the ticks (joint states and wrenches) and the actions in this thread; critic updates, services and
    # parameters on the executor's
    run_node(node, node.hot, node.hot.spin, on_exit, node.params.thread_priority)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
