"""``ros2 run bresa_controller controller``: the 1 kHz Cartesian impedance controller with the reflex.

One tick per joint-state message (no timer), in the main thread's hot loop (``bresa_msgs_py.hot_loop``:
no executor on the 1 kHz path, nor for the actions; critic updates, services and parameters are served
by an executor on another thread): validate, observe (Pinocchio kinematics + F/T wrench ->
s_hat), step the running action through the shared control loop (``ControlLoop.begin`` ->
``ActionRun.step``: the reflex asks Q_risk (the TorchScript file) about (s_hat, a_hat), then the impedance
torque is published), or hold the pose between actions. On a reflex the controller holds the current
pose and publishes ``/bresa/reflex`` and the action result in the same tick.

Faults: a malformed or out-of-range action is rejected (a "rejected" result, logged) and the pose is
held; a joint state older than ``max_state_age`` gets zero torque (the driver's gravity compensation
holds the arm) with a warning (``max_state_age: 0`` turns the check off: in lockstep the sim steps only
when the controller answers, so no state can be late); no F/T wrench for ``max_wrench_age`` of joint
states (the sensor's driver gone: the constraint and Q_risk would read a frozen force; on the robot,
``franka.yaml``) ends the running action with an error, holds the pose and rejects actions until a
wrench arrives; a critic file that
fails to load keeps the previous critic, and without any critic a Bresa controller rejects actions
(saying why). ``dry_run`` publishes the torques on ``/bresa/controller/effort_dry_run`` and commands zero.

``/bresa_controller/home`` (std_srvs/Trigger) brings the peg back to the start without a person
(``bresa_controller.homing``: up out of the channel, over the walls, down at ``home_start``); it answers
when the peg is there, or with ``success: false`` after a contact or ``home_timeout`` (holding). The
agent's ``reset_service`` can name it (on the robot; in the sim it leaves the spheres where they are).
"""
from __future__ import annotations

import queue
import threading
import time

import numpy as np
import rclpy
import torch
from geometry_msgs.msg import WrenchStamped
from rclpy.node import Node
from sensor_msgs.msg import JointState as JointStateMsg
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import Trigger

from bresa_controller.control_loop import ActionRun, ControlLoop, EndReason
from bresa_controller.critic import CriticLoadError, TorchScriptCritic
from bresa_controller.ft_tare import WrenchTare
from bresa_controller.homing import Homing, HomingConfig, HomingStatus
from bresa_controller.impedance import CartesianImpedance, ImpedanceConfig, warm_up
from bresa_controller.reflex import Reflex
from bresa_controller.robot_model import load_pinocchio
from bresa_controller.robot_plant import RobotPlant
from bresa_controller.trajectory_controller import TrajectoryConfig, TrajectoryController
from bresa_msgs_py import cdr
from bresa_msgs_py.contract import ContractError
from bresa_msgs_py.events import (
    SEGMENT_WIDTH, ActionCommand, ActionLimits, ActionResult, CriticUpdate, ReflexEvent,
)
from bresa_msgs_py.executor_thread import StartupError, prepare_node_process, run_node, start_node
from bresa_msgs_py.hot_loop import HotLoop
from bresa_msgs_py.parameters import require_declared
from bresa_msgs_py.qos import critic_qos, event_qos, sensor_qos
from bresa_msgs_py.realtime import check_priority
from bresa_msgs_py.robot import EffortCommand, JointState, Wrench
from bresa_msgs_py.throttle import Throttle
from bresa_msgs_py.topics import TopicNames

DRY_RUN_TOPIC = "/bresa/controller/effort_dry_run"
REHOLD_SERVICE = "/bresa_controller/rehold"
HOME_SERVICE = "/bresa_controller/home"
TARE_SERVICE = "/bresa_controller/tare"
NO_WRENCH_YET = 10**9
"""``wrench_gap`` before the first wrench (any count of joint states since one is below it)."""


class TickRequest:
    """A call of ``HOME_SERVICE`` or ``TARE_SERVICE``, handed from the service's thread to the ticks' and
    answered there: a homing (then a tare, with ``home_tare``) or a tare alone."""

    def __init__(self, kind: str, tare_after: bool = False) -> None:
        self.kind = kind
        """"homing" or "tare"."""
        self.doing = "homing" if kind == "homing" else "taring the F/T sensor"
        self.tare_after = tare_after
        self.done = threading.Event()
        self.success, self.message = False, ""
        self.homing: Homing | None = None
        """The homing the ticks run for it (made at its first tick)."""
        self.tare: WrenchTare | None = None
        """The tare the ticks fill (a tare alone, or after the homing)."""
        self.said = ""
        """What the homing said, before the tare's result."""

    def answer(self, success: bool, message: str) -> None:
        self.success, self.message = success, message
        self.done.set()


def segment_rows(segments) -> np.ndarray:
    """The control loop's segments as ActionResult rows (``bresa_msgs_py.events.SEGMENT_FIELDS``)."""
    rows = np.zeros((len(segments), SEGMENT_WIDTH))
    for row, seg in zip(rows, segments):
        continued = seg.next_minor_action is not None
        row[:] = np.concatenate([seg.state, seg.minor_action, seg.next_state,
                                 [float(seg.cost), float(seg.success), float(continued)],
                                 seg.next_minor_action if continued else np.zeros(4)])
    return rows


class ControllerNode(Node):
    def __init__(self) -> None:
        super().__init__("bresa_controller")
        p = self.declare_parameter
        self.eps_safe = float(p("eps_safe", 0.45).value)
        self.use_reflex = bool(p("reflex", True).value)
        self.dry_run = bool(p("dry_run", False).value)
        self.max_state_age = float(p("max_state_age", 0.01).value)
        # off by default: the sim publishes the wrench with each joint state, so a sim that dies stops both,
        # and a wrench sample dropped by DDS on a loaded machine is no lost sensor; franka.yaml sets 0.05 s
        max_wrench_age = float(p("max_wrench_age", 0.0).value)
        force_limit = float(p("force_limit", 30.0).value)
        a_max = float(p("a_max", 0.03).value)
        self.limits = ActionLimits(dp_max=a_max, stiffness_min=float(p("stiffness_min", 300.0).value),
                                   stiffness_max=float(p("stiffness_max", 1000.0).value))
        d = TrajectoryConfig()
        self.trajectory_config = TrajectoryConfig(
            speed=float(p("speed", d.speed).value), tolerance=float(p("tolerance", d.tolerance).value),
            minor_action_size=float(p("minor_action_size", d.minor_action_size).value),
            minor_action=str(p("minor_action", d.minor_action).value),
            kz=float(p("kz", d.kz).value), kr=tuple(float(v) for v in p("kr", list(d.kr)).value),
            dt=float(p("dt", d.dt).value))
        self.max_ticks = int(round(float(p("action_time", 0.75).value) / self.trajectory_config.dt))
        if not (np.isfinite(max_wrench_age) and max_wrench_age >= 0):
            raise ValueError(f"max_wrench_age must be >= 0 s (0: no check), got {max_wrench_age}")
        self.max_wrench_ticks = int(round(max_wrench_age / self.trajectory_config.dt))
        """Joint states without a wrench after which the F/T reading counts as lost (0: no check). Counted in
        messages, not by stamps: the sensor's driver may stamp on another clock, and lockstep runs sim time."""
        self.tip_z = float(p("tip_z", 0.11).value)
        goal = [float(v) for v in (p("goal", [0.5035, 0.1, 0.02]).value or [])]
        self.goal = tuple(goal) if len(goal) == 3 and goal[2] > 0 else None  # radius 0: no goal check
        self.nullspace_stiffness = float(p("nullspace_stiffness", 10.0).value)
        h = HomingConfig()
        self.homing_config = HomingConfig(
            start=tuple(float(v) for v in p("home_start", list(h.start)).value),
            clearance_z=float(p("home_clearance_z", h.clearance_z).value), speed=float(p("home_speed", h.speed).value),
            stiffness=float(p("home_stiffness", h.stiffness).value),
            tolerance=float(p("home_tolerance", h.tolerance).value),
            force_limit=float(p("home_force_limit", h.force_limit).value),
            timeout=float(p("home_timeout", h.timeout).value),
            release_time=float(p("home_release_time", h.release_time).value))
        self.home_tare = bool(p("home_tare", False).value)
        """Tare the F/T sensor at the start after each homing (a real sensor; the sim's reads tared)."""
        self.tare_samples = int(p("tare_samples", 100).value)
        self.tare_max_spread = float(p("tare_max_spread", 2.0).value)
        WrenchTare(self.tare_samples, self.tare_max_spread)  # bad values: the error at start-up
        self.force_limit, self.a_max = force_limit, a_max
        self.stats_path = p("stats_path", "").value
        self.thread_priority = check_priority(p("thread_priority", 0).value)
        """SCHED_FIFO priority of the ticks' thread (0: the default scheduler; ``bresa_msgs_py.realtime``)."""
        self.topics = TopicNames.declare(self)

        self.model, _, self.tip = load_pinocchio()
        self.critic: TorchScriptCritic | None = None
        critic_path = p("critic_path", "").value
        if critic_path:
            self.critic = TorchScriptCritic(critic_path)  # at start-up a bad file is fatal: say why and stop
            self.get_logger().info(f"critic {critic_path} (version {self.critic.version}, "
                                   f"{self.critic.evaluator} evaluator)")
        self.controller: TrajectoryController | None = None
        self.loop: ControlLoop | None = None
        self.run: ActionRun | None = None
        self.seq = -1
        self.wrench = np.zeros(6)
        """The F/T reading less ``wrench_bias`` (what the state, the constraint and Q_risk see)."""
        self.wrench_raw = np.zeros(6)
        self.wrench_bias = np.zeros(6)
        """The sensor's bias in its frame, from the last tare (``TARE_SERVICE``)."""
        self.wrench_frame = "world"
        self.wrench_gap = NO_WRENCH_YET
        """Joint states since the last wrench (none yet: the F/T reading is not there)."""
        self.stale_wrench_ticks = 0
        """Ticks on a wrench older than the one before their state (the sim publishes one with each state)."""
        self.max_wrench_gap = 0
        """The most joint states in a row without a wrench, after the first wrench."""
        self._pending: ActionCommand | None = None
        self._rehold = False
        self._request: TickRequest | None = None
        """The homing or tare the ticks run (no action runs meanwhile)."""
        self._lock = threading.Lock()
        self._loading = False
        self._critic_updates: queue.Queue = queue.Queue()
        threading.Thread(target=self._load_critics, daemon=True).start()
        self.ticks = 0
        self.tick_times: list[float] = []
        self.rejected = {"joint_state": 0, "wrench": 0}
        """Malformed 1 kHz inputs so far (each rejected and logged, at most once a second)."""
        # the 1 kHz fault paths log once a second (rclpy's own throttle costs ~0.5 ms per call)
        self._log_wrench, self._log_tick, self._log_state, self._log_stale, self._log_silent = (
            Throttle(1.0) for _ in range(5))

        self.pub_effort = self.create_publisher(Float64MultiArray, self.topics.effort_commands, sensor_qos())
        self.pub_dry = self.create_publisher(Float64MultiArray, DRY_RUN_TOPIC, sensor_qos()) if self.dry_run else None
        self.pub_reflex = self.create_publisher(Float64MultiArray, self.topics.reflex, event_qos())
        self.pub_result = self.create_publisher(Float64MultiArray, self.topics.action_result, event_qos())
        # the 1 kHz inputs and the actions on the hot loop (the main thread), in the order a wake-up hands
        # them out: the wrench and an action before the joint state, whose tick uses this tick's reading and
        # starts the action (on the executor thread, an action also cost the ticks the GIL for its dispatch)
        self.hot = HotLoop(self)
        # the joint states and wrenches arrive serialized (raw): rclpy's conversion to Python messages
        # cost more than the contract's reading of the bytes (``bresa_msgs_py.cdr``)
        self.hot.create_subscription(WrenchStamped, self.topics.wrench, self._on_wrench, sensor_qos(), raw=True)
        self.hot.create_subscription(Float64MultiArray, self.topics.action, self._on_action, event_qos())
        self.hot.create_subscription(JointStateMsg, self.topics.joint_states, self._on_joint_state, sensor_qos(),
                                     raw=True)
        self.create_subscription(String, self.topics.critic, self._on_critic, critic_qos())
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
        self.wrench_gap = 0

    def _on_action(self, msg) -> None:
        try:
            cmd = self.limits.check(ActionCommand.from_msg(msg))
        except ContractError as exc:
            self.get_logger().warn(f"action rejected, holding: {exc}")
            seq = int(msg.data[0]) if len(msg.data) and np.isfinite(msg.data[0]) and msg.data[0] >= 0 else 0
            self._publish_result(seq, np.zeros(4), "rejected", error=str(exc))
            return
        if self.use_reflex and self.critic is None and not self._loading and np.any(cmd.dp != 0):
            # (a zero action, a hold, has no a_hat to check; while a critic loads, the action waits for it)
            self._publish_result(cmd.seq, np.zeros(4), "rejected", error="no critic loaded (publish /bresa/critic)")
            self.get_logger().warn("action rejected: Bresa needs a critic and none is loaded")
            return
        if self._wrench_lost():
            self._publish_result(cmd.seq, np.zeros(4), "rejected", error=self._wrench_lost_why())
            return
        with self._lock:
            if self._request is not None:
                why = f"the controller is {self._request.doing}"
                self._publish_result(cmd.seq, np.zeros(4), "rejected", error=why)
                return
            if self.run is not None or self._pending is not None:
                self._publish_result(cmd.seq, np.zeros(4), "rejected", error="an action is running")
                return
            self._pending = cmd

    def _on_critic(self, msg) -> None:
        try:
            update = CriticUpdate.from_msg(msg)
        except ContractError as exc:
            self.get_logger().warn(f"critic update rejected: {exc}")
            return

        self._loading = True
        self._critic_updates.put(update)

    def _load_critics(self) -> None:
        """Critic updates, in order, off the tick (a load takes tens of ms); an older version is skipped."""
        while True:
            update = self._critic_updates.get()
            if self.critic is not None and update.version <= self.critic.version:
                self.get_logger().info(f"critic version {update.version} skipped: version {self.critic.version} is newer")
            else:
                try:
                    critic = TorchScriptCritic(update.path)
                    self.critic = critic  # one reference swap: the next tick uses it
                    self.get_logger().info(f"critic version {update.version} loaded from {update.path} "
                                           f"({critic.evaluator} evaluator)")
                except CriticLoadError as exc:
                    self.get_logger().error(f"{exc}; keeping the previous critic")
            if self._critic_updates.empty():
                self._loading = False

    def _on_rehold(self, request, response):
        """End the running and the waiting action now (their results say so) and re-hold at the next state.
        Done here, in order with the action callbacks, so that an action sent after this call is kept:
        it starts on the next tick, after the re-hold (clearing at that tick lost such actions)."""
        self._end_actions("controller re-held (reset)", rehold=True)
        response.success, response.message = True, "holding the pose of the next state"
        return response

    def _end_actions(self, why: str, rehold: bool = False) -> None:
        """End the running and the waiting action (their results say ``why``); ``rehold``: and re-hold at the
        next state."""
        with self._lock:
            run, self.run = self.run, None
            pending, self._pending = self._pending, None
            self._rehold = self._rehold or rehold
        if run is not None:
            self._publish_result(self.seq, np.zeros(4), "error", error=why)
        if pending is not None:
            self._publish_result(pending.seq, np.zeros(4), "rejected", error=why)

    def _on_home(self, request, response):
        """Home the peg (the ticks do it; with ``home_tare``, then tare the F/T sensor there) and answer when
        it has ended."""
        tare_s = self.tare_samples * self.trajectory_config.dt if self.home_tare else 0.0
        limit = self.homing_config.timeout + tare_s
        return self._serve(TickRequest("homing", self.home_tare), limit, response)

    def _on_tare(self, request, response):
        """Tare the F/T sensor: hold still for ``tare_samples`` readings, their mean is the bias from now on
        (refused when the force spread over ``tare_max_spread``: moving, or in contact)."""
        return self._serve(TickRequest("tare"), self.tare_samples * self.trajectory_config.dt, response)

    def _serve(self, call: TickRequest, limit_s: float, response):
        """Hand ``call`` to the ticks and answer when they have ended it. The executor's thread waits here:
        parameters, the re-hold and a second call answer after it (the critic updates load on their own
        thread), and actions are rejected until then."""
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
                why = "shutting down" if not self.context.ok() else \
                    f"nothing to end it within {limit_s + 5.0:g} s: no joint states, or no F/T readings for a tare"
                call.answer(False, f"{call.kind} stopped: {why}")
        if call.success:
            self.get_logger().info(f"{call.kind}: {call.message}")
        else:
            self.get_logger().warn(f"{call.kind}: {call.message}")
        response.success, response.message = call.success, call.message
        return response

    def _request_tick(self) -> None:
        """One tick of the homing or tare (``_request`` set): command it, answer when it ends."""
        call = self._request
        if call.kind == "homing" and call.tare is None:
            if call.homing is None:
                call.homing = Homing(self.controller, self.homing_config)
            status, tau = call.homing.step()
            if tau is not None:
                self._command(tau)
                return
            if status is not HomingStatus.DONE or not call.tare_after:
                self._end_request(status is HomingStatus.DONE, call.homing.message)
                self._command(self.controller.command())
                return
            call.said = call.homing.message + "; "  # at the start: the tare, holding there
        if call.tare is None:
            call.tare = WrenchTare(self.tare_samples, self.tare_max_spread)
            self.controller.hold()
        elif self.wrench_gap == 1 and call.tare.add(self.wrench_raw):  # a reading that came since the last tick
            bias, said = call.tare.result()
            if bias is not None:
                self.wrench_bias = bias
                self.wrench = self.wrench_raw - bias
            self._end_request(bias is not None, call.said + said)
        self._command(self.controller.command())

    def _end_request(self, success: bool, message: str) -> None:
        """The homing or tare has ended (or never started): hold where the peg is and answer the call."""
        self.controller.hold()
        with self._lock:
            call, self._request = self._request, None
        if call is not None:
            call.answer(success, message)

    def _wrench_lost(self) -> bool:
        return 0 < self.max_wrench_ticks < self.wrench_gap

    def _wrench_lost_why(self) -> str:
        gap = "no F/T wrench yet" if self.wrench_gap >= NO_WRENCH_YET else \
            f"no F/T wrench for {self.wrench_gap * self.trajectory_config.dt * 1e3:.0f} ms of joint states"
        return f"{gap} (is the sensor's driver publishing {self.topics.wrench}?)"

    def _on_wrench_lost(self) -> None:
        """The F/T reading is lost (``max_wrench_age``): end what runs (the constraint would read a frozen
        force), hold the pose, say why."""
        why = self._wrench_lost_why()
        if self._log_silent():
            self.get_logger().warn(f"{why}: holding, actions rejected{self._log_silent.note()}")
        if self.run is not None or self._pending is not None:
            self._end_actions(why)
            self.controller.hold()
        if self._request is not None:
            self._end_request(False, f"{self._request.kind} stopped: {why}")

    def _risk(self, state: np.ndarray, minor_action: np.ndarray) -> float:
        return self.critic.risk(state, minor_action)

    # -- the tick --------------------------------------------------------------------------------------
    def _on_joint_state(self, data: bytes) -> None:
        try:
            self._tick(data)
        except Exception as exc:  # never let a bug kill the 1 kHz loop silently: hold with zero torque, say why
            if not self.context.ok():  # shutting down: the publishers are gone
                return
            self.pub_effort.publish(self._zero)
            with self._lock:
                run, self.run, self._pending = self.run, None, None
            if run is not None:
                self._publish_result(self.seq, np.zeros(4), "error", error=f"controller: {type(exc).__name__}: {exc}")
            if self._log_tick():
                self.get_logger().error(f"tick failed, zero torque: {type(exc).__name__}: {exc}{self._log_tick.note()}")

    def _tick(self, data: bytes) -> None:
        start = time.perf_counter()
        try:
            js = JointState.from_cdr(data)
        except ContractError as exc:
            self.rejected["joint_state"] += 1
            if self._log_state():
                self.get_logger().warn(f"joint state rejected: {exc}{self._log_state.note()}")
            return
        if self.max_state_age > 0:  # 0: no check (lockstep)
            age = self.get_clock().now().nanoseconds * 1e-9 - js.stamp_ns * 1e-9
            if age > self.max_state_age:
                self.pub_effort.publish(self._zero)
                if self._log_stale():
                    self.get_logger().warn(f"joint state {1e3 * age:.1f} ms old (> {1e3 * self.max_state_age:.0f} ms): "
                                           f"zero task torque{self._log_stale.note()}")
                return
        if self.controller is None or self._rehold:
            self._start_controller(js)
        self.wrench_gap += 1
        if 1 < self.wrench_gap < NO_WRENCH_YET:
            self.stale_wrench_ticks += 1
            self.max_wrench_gap = max(self.max_wrench_gap, self.wrench_gap)
        wrench = self.wrench
        if self.wrench_frame not in ("world", ""):  # a sensor-frame reading: into world axes
            R = self.controller.impedance.rotation if self.controller.impedance._has_state else np.eye(3)
            wrench = np.concatenate([R @ wrench[:3], R @ wrench[3:]])
        self.controller.observe(js.position, js.velocity, wrench)
        wrench_lost = self._wrench_lost()
        if wrench_lost:
            self._on_wrench_lost()
        if self._request is not None and self.run is None:
            self._request_tick()
            self.ticks += 1
            return
        with self._lock:
            waits_for_critic = self.use_reflex and self.critic is None and self._loading
            # (a re-hold requested since this tick began is done first, at the next tick)
            if (self.run is None and self._pending is not None and not waits_for_critic and not self._rehold
                    and not wrench_lost):
                cmd, self._pending = self._pending, None
                self.seq = cmd.seq
                reflex = Reflex(self._risk, self.eps_safe) if self.use_reflex and self.critic is not None else None
                self.loop.segment_every = cmd.segment_every
                self.run = self.loop.begin(cmd.action, reflex)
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

    def _start_controller(self, js: JointState) -> None:
        impedance = CartesianImpedance(self.model, self.model.createData(), self.tip,
                                       ImpedanceConfig(Kz=self.trajectory_config.kz, Kr=self.trajectory_config.kr,
                                                       posture=tuple(js.position),
                                                       nullspace_stiffness=self.nullspace_stiffness))
        impedance.forward(js.position, js.velocity)
        self.controller = TrajectoryController(impedance, self.trajectory_config, impedance.rotation, self.tip_z)
        self.controller.observe(js.position, js.velocity, self.wrench)
        self.controller.hold()
        plant = RobotPlant(self.controller, self._command, self.force_limit, self.a_max, self.goal)
        self.loop = ControlLoop(plant, max_minor_steps=self.max_ticks)
        with self._lock:  # ``_on_rehold`` has ended the actions; one waiting now came after it and stays
            self._rehold = False

    def _finish(self, run: ActionRun, outcome) -> None:
        """The action ended: report it, then hold the current pose (this tick's torque if none was sent)."""
        if outcome.reason is EndReason.REFLEX:
            self.pub_reflex.publish(ReflexEvent(self.seq, float(outcome.reflex_risk), run.tripped_minor_action,
                                                outcome.executed_action, time.time_ns()).to_msg())
        self._publish_result(self.seq, outcome.executed_action, outcome.reason.value, cost=outcome.cost,
                             success=outcome.success, minor_steps=outcome.minor_steps, error=outcome.error or "",
                             segments=outcome.segments)
        with self._lock:
            if self.run is run:
                self.run = None
        executed_this_tick = outcome.reason in (EndReason.VIOLATION, EndReason.SUCCESS, EndReason.ERROR)
        self.controller.hold()
        if not executed_this_tick:
            self._command(self.controller.command())

    def _publish_result(self, seq: int, executed: np.ndarray, reason: str, cost: bool = False, success: bool = False,
                        minor_steps: int = 0, error: str = "", segments=()) -> None:
        """``segments``: the control loop's ``Segment``s of the action, sent as rows."""
        state = self.controller.state if self.controller is not None else np.zeros(12)
        self.pub_result.publish(ActionResult(seq, executed, state.copy(), cost, success, reason, minor_steps, error,
                                             segment_rows(segments)).to_msg())

    def _command(self, tau: np.ndarray) -> None:
        msg = cdr.float64_array(tau)
        if self.dry_run:
            self.pub_dry.publish(msg)
            self.pub_effort.publish(self._zero)
        else:
            self.pub_effort.publish(msg)

    def write_stats(self) -> None:
        """Tick compute times (s) to ``stats_path`` (for ``bresa bench graph``)."""
        if self.stats_path:
            import json
            from pathlib import Path

            tmp = Path(self.stats_path).with_suffix(".tmp")
            tmp.write_text(json.dumps({"ticks": self.ticks, "tick_s": self.tick_times[-100_000:],
                                       "stale_wrench_ticks": self.stale_wrench_ticks,
                                       "max_wrench_gap": self.max_wrench_gap}))
            tmp.replace(self.stats_path)

    def shutdown(self) -> None:
        """Command zero torque once more (the driver's gravity compensation holds the arm)."""
        try:
            self.pub_effort.publish(self._zero)
        except Exception:  # the context may be gone already
            pass


def main(args=None) -> int:
    prepare_node_process()
    # batch-1 Q_risk gains nothing from a second OpenMP thread, and waiting for one on a busy 2-core
    # machine made the critic's p99 16 ms (0.14 ms on one thread)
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
    run_node(node, node.hot, node.hot.spin, on_exit, node.thread_priority)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
