"""The decision loop over the node graph: ``train --transport ros`` and ``evaluate --transport ros``.

``GraphEnv`` is the maze env seen through topics: ``step(a)`` publishes ``/bresa/action`` and waits for
``/bresa/action_result`` (the controller runs the control loop, with Bresa's reflex when its ``reflex``
parameter is on), and ``reset()`` calls ``/sim/reset`` and re-holds the controller. The decision loop,
the agent and the trainer are the in-process ones (``decision_loop.run_episode``, ``seed_run.train_seed``); the
safety critic reaches the controller as TorchScript (``critic_export``) on ``/bresa/critic`` after
pretraining and after every episode. If the sim or controller goes away, the action times out, the
episode ends as failed (its error recorded) and the next reset waits until the graph is back.

On the robot there is no sim: the agent node's parameter ``sim_node`` ("" there; the sim's node name
here) says whose parameters hold the sim's env settings, and ``reset_service`` ("" there; ``/sim/reset``
here) the Trigger that puts the peg at the start before an episode: the controller's
``/bresa_controller/home`` homes the arm (it answers once the peg is there, seconds later). With none, the
operator does: the agent logs what to do and waits for a call of its ``/bresa_agent/start`` (std_srvs/Trigger).
A homing that answers failure (a contact on the way) is not tried again: the operator takes over.

The results and reflexes are waited on in the deciding thread (``bresa_msgs_py.hot_loop``), as the
controller waits on its joint states: no executor dispatch and no hand-over to another thread between
the controller's message and the decision it answers. The services (sim reset, re-hold) and parameters
keep an executor thread.
"""

from __future__ import annotations

import dataclasses
import sys
import threading
import time
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import gymnasium as gym
import numpy as np
import rclpy
from rcl_interfaces.srv import GetParameters
from rclpy.node import Node
from rclpy.parameter import parameter_value_to_python
from std_srvs.srv import Trigger

from bresa_agent.config import ConfigError
from bresa_agent.graph.agent_parameters import AGENT_PARAMETERS, SIM_RESET
from bresa_agent.graph.node_specs import CONTROLLER, NODE_ENV_KEYS, SIM, env_differences
from bresa_agent.learning.critic_export import export_critic, first_version
from bresa_core.control_loop import ActionOutcome, EndReason, Segment
from bresa_msgs_py.contract import ContractError
from bresa_msgs_py.events import ActionCommand, ActionResult, CriticUpdate, ReflexEvent, segment_fields
from bresa_msgs_py.executor_thread import SWITCH_INTERVAL_S, ExecutorThread, freeze_startup_heap
from bresa_msgs_py.hot_loop import HotLoop
from bresa_msgs_py.parameters import declare_table, require_declared
from bresa_msgs_py.qos import critic_qos, event_qos
from bresa_msgs_py.shutdown import shutdown_rclpy
from bresa_msgs_py.topics import TopicNames, message_type
from bresa_sim.cmdp import EpisodeNotStarted, ReflexSetting
from bresa_sim.maze import MazeConfig, MazeLayout
from bresa_sim.maze.env import ACTION_FIELDS, maze_reward, maze_spaces

CONTROLLER_REHOLD = "/bresa_controller/rehold"
OPERATOR_START = "/bresa_agent/start"
"""Served by the agent when no ``reset_service`` puts the peg at the start: the operator's go."""
STARTUP_GRACE_S = 30.0
"""Before the graph's first answer, waiting this long for the nodes (they load MuJoCo, Pinocchio and a
critic) is start-up, logged once; after it, or once the graph has answered, a silent node is warned of."""


class GraphLost(EpisodeNotStarted):
    """The graph's nodes answered before and did not come back within ``reset_timeout``: a fault in
    mid-run, not bad input (nodes that never come up are a TimeoutError). Training stops at a checkpoint
    of its last episode, a model test keeps its episodes; both continue with ``--resume``."""


def _segment(row: np.ndarray) -> Segment:
    """A row of ActionResult.segments as the control loop's Segment."""
    f = segment_fields(row)
    return Segment(
        f["state"].copy(),
        f["minor_action"].copy(),
        f["next_state"].copy(),
        bool(f["cost"][0]),
        bool(f["success"][0]),
        f["next_minor_action"].copy() if f["continued"][0] else None,
    )


class GraphEnv(ReflexSetting, gym.Env):
    """The maze CMDP whose control loop runs in the controller node (Gymnasium API, plus ``last_outcome``).
    Its reflex is the controller's (its ``reflex`` parameter): ``set_reflex`` here is held, not used."""

    metadata = {"render_modes": []}
    action_fields = ACTION_FIELDS

    def __init__(
        self,
        config: MazeConfig,
        node: Node,
        topics: TopicNames = TopicNames(),
        action_timeout: float = 10.0,
        reset_timeout: float = 60.0,
        sim_node: str = SIM,
        reset_service: str = SIM_RESET,
    ):
        self.node = node
        self.sim_node, self.reset_service = sim_node, reset_service
        """The sim's node name ("": none, the robot) and the service that resets the arm ("": the operator)."""
        self._operator_go = threading.Event()
        if reset_service != SIM_RESET:  # the operator resets, or takes over from a homing that failed
            node.create_service(Trigger, OPERATOR_START, self._on_operator_start)
        self.use_config(config)
        self.control_loop = SimpleNamespace(record=False, segment_every=0)
        """Recording per tick stays in the controller; ``segment_every`` rides on each ActionCommand."""
        self.action_timeout, self.reset_timeout = action_timeout, reset_timeout
        self._graph_up = False
        self._fresh = False
        """Reset, and no action since: a reset now (the trainer's and the model test's seeding one, then the
        episode's) would put the arm where it is, and on the robot ask the operator twice."""
        self.decisions = 0
        self.last_outcome: ActionOutcome | None = None
        self._state = np.zeros(12)
        self._arc = 0.0
        self._seq = 0
        self._results: dict[int, ActionResult] = {}
        self._reflexes: dict[int, tuple[ReflexEvent, int]] = {}
        self.reflex_latencies_s: list[float] = []
        """Wall time from the risk crossing (ReflexEvent stamp) to its arrival here, per reflex."""
        self.pub_action = node.create_publisher(message_type("action"), topics.action, event_qos())
        self.pub_critic = node.create_publisher(message_type("critic"), topics.critic, critic_qos())
        self.hot = HotLoop(node)  # the reflex first: of one wake-up, it is handed out before the result
        self.hot.create_subscription(message_type("reflex"), topics.reflex, self._on_reflex, event_qos())
        self.hot.create_subscription(message_type("action_result"), topics.action_result, self._on_result, event_qos())
        self._make_clients()

    def use_config(self, config: MazeConfig) -> None:
        """The env settings the agent's side uses (the maze layout, the action bounds, the horizon, the
        reward): a model test through the graph takes the nodes' (``model_test.Tester``)."""
        self.config = config
        self.layout = MazeLayout.load(config.layout)
        self.action_space, self.observation_space = maze_spaces(config, self.layout)
        self.horizon = config.horizon

    # -- messages (the deciding thread, in ``_act``'s wait) -------------------------------------------
    def _on_result(self, msg) -> None:
        try:
            result = ActionResult.from_msg(msg)
        except ContractError as exc:
            self.node.get_logger().warn(f"action result rejected: {exc}")
            return
        self._results[result.seq] = result

    def _on_reflex(self, msg) -> None:
        received = time.time_ns()
        try:
            event = ReflexEvent.from_msg(msg)
        except ContractError as exc:
            self.node.get_logger().warn(f"reflex event rejected: {exc}")
            return
        self.reflex_latencies_s.append((received - event.stamp_ns) * 1e-9)
        self._reflexes[event.seq] = (event, received)

    # -- the graph ------------------------------------------------------------------------------------
    def publish_critic(self, path: Path, version: int) -> None:
        self.pub_critic.publish(CriticUpdate(str(Path(path).resolve()), version, time.time_ns()).to_msg())

    def _make_clients(self) -> None:
        """Fresh service clients (after a server went away, a new client matches its restart at once)."""
        for name in ("sim_reset", "rehold"):
            if getattr(self, name, None) is not None:
                self.node.destroy_client(getattr(self, name))
        self.sim_reset = self.node.create_client(Trigger, self.reset_service) if self.reset_service else None
        self.rehold = self.node.create_client(Trigger, CONTROLLER_REHOLD)

    def _on_operator_start(self, request, response):
        self._operator_go.set()
        response.success, response.message = True, "the episode starts"
        return response

    def _wait_for_operator(self, why: str = "") -> None:
        """The operator puts the peg at the start and calls ``/bresa_agent/start`` (no timeout: a person);
        ``why``: the homing that failed before (logged as a warning)."""
        self._operator_go.clear()
        log = self.node.get_logger()
        (log.warn if why else log.info)(
            f"episode reset{': ' + why if why else ''}: put the peg at the start, then "
            f"`ros2 service call {OPERATOR_START} std_srvs/srv/Trigger`"
        )
        while not self._operator_go.wait(0.5):
            if not self.node.context.ok():  # Ctrl-C: no episode started, the run stops at a checkpoint of it
                raise EpisodeNotStarted(f"stopped while waiting for the operator's {OPERATOR_START}")

    @staticmethod
    def _answer(future, timeout: float):
        """A service call's response (the executor thread completes the future), or None after ``timeout``."""
        deadline = time.monotonic() + timeout
        while not future.done() and time.monotonic() < deadline:
            time.sleep(0.001)
        return future.result() if future.done() else None

    def _call(self, client, timeout: float, answer_timeout: float | None = None) -> tuple[bool, str]:
        """(success, why not) of a Trigger call: the service within ``timeout``, its answer within
        ``answer_timeout`` (default ``timeout``)."""
        if not client.wait_for_service(timeout_sec=timeout):
            return False, "does not answer"
        answer_timeout = timeout if answer_timeout is None else answer_timeout
        response = self._answer(client.call_async(Trigger.Request()), answer_timeout)
        if response is None:
            return False, "does not answer"
        return response.success, "" if response.success else f"failed: {response.message}"

    def node_parameters(self, timeout: float | None = None) -> dict[str, Any]:
        """The env settings the controller and the sim hold as parameters (``node_specs.NODE_ENV_KEYS``) and
        the controller's ``reflex``, read from their parameter services; waits (logging) up to
        ``timeout`` (``reset_timeout``) for the nodes to come up, then TimeoutError."""
        timeout = self.reset_timeout if timeout is None else timeout
        start, found = time.monotonic(), {}
        nodes = [(CONTROLLER, (*NODE_ENV_KEYS[CONTROLLER], "reflex", "eps_safe"))]
        if self.sim_node:  # (none on the robot)
            nodes.append((self.sim_node, NODE_ENV_KEYS[SIM]))
        for name, keys in nodes:
            client = self.node.create_client(GetParameters, f"/{name}/get_parameters")
            try:
                while not client.wait_for_service(timeout_sec=1.0):
                    if time.monotonic() - start > timeout:
                        raise TimeoutError(
                            f"/{name}/get_parameters did not answer within {timeout} s (is the {name} node running?)"
                        )
                    self.node.get_logger().info(f"waiting for the {name} node's parameters", once=True)
                response = self._answer(client.call_async(GetParameters.Request(names=list(keys))), 10.0)
                if response is None:
                    raise TimeoutError(f"/{name}/get_parameters did not answer")
                found.update(zip(keys, (parameter_value_to_python(v) for v in response.values)))
            finally:
                self.node.destroy_client(client)
        return found

    def position(self) -> np.ndarray:
        return self._state[:3]

    def state(self) -> np.ndarray:
        return self._state

    def check_action(self, action: np.ndarray) -> np.ndarray:
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != (4,) or not np.isfinite(a).all():
            raise ValueError(f"maze action must be 4 finite numbers (dx, dy, K1, K2), got {a.tolist()}")
        return np.clip(a, self.action_space.low, self.action_space.high)

    def _act(self, action: np.ndarray, recovery: bool = False) -> ActionResult | None:
        self._seq += 1
        seq = self._seq
        self._results.clear()  # late answers to actions that timed out: nothing waits for them any more
        self._reflexes = {k: v for k, v in self._reflexes.items() if k >= seq}
        self.pub_action.publish(
            ActionCommand(
                seq,
                action[:2],
                float(action[2]),
                float(action[3]),
                recovery,
                int(self.control_loop.segment_every),
                time.time_ns(),
            ).to_msg()
        )
        deadline = time.monotonic() + self.action_timeout
        while seq not in self._results and self.node.context.ok():
            if (remaining := deadline - time.monotonic()) <= 0:
                break
            self.hot.spin_once(remaining)
        return self._results.pop(seq, None)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Home the sim (new spheres; on the robot, ``reset_service`` or the operator), re-hold the controller,
        then read the state with a zero action. Waits (logging) until the sim and the controller answer.
        Right after a reset it only reseeds."""
        super().reset(seed=seed)
        if self._fresh:
            return self._state.astype(np.float32), {}
        operator = self.sim_reset is None
        if operator:
            self._wait_for_operator()
        start = time.monotonic()
        log = self.node.get_logger()
        while True:
            # the sim's reset answers at once (2 s, and a sim killed since is found by the retries with
            # new clients); a homing answers when the peg is at the start: the reset's whole time limit
            answer_timeout = 2.0 if self.reset_service == SIM_RESET else max(2.0, self.reset_timeout)
            reset, why = (True, "") if operator else self._call(self.sim_reset, 2.0, answer_timeout)
            refused = not reset and why != "does not answer"  # it answered that it failed
            if refused and self.reset_service != SIM_RESET:
                # a homing that failed (a contact on the way) is not tried again by itself: a person looks
                self._wait_for_operator(f"{self.reset_service} {why}")
                operator, start = True, time.monotonic()
                continue
            if not reset:
                server = "sim" if self.reset_service == SIM_RESET else "homing"
                why = f"{self.reset_service} {why}" + ("" if refused else f" (is the {server} node running?)")
            elif not self._call(self.rehold, 2.0)[0]:
                why = f"{CONTROLLER_REHOLD} does not answer (is the controller node running?)"
            else:
                result = self._act(np.array([0.0, 0.0, self.config.stiffness_max, self.config.stiffness_max]))
                if result is not None and result.reason != "rejected":
                    break
                why = result.error if result is not None else "no action result"
            waited = time.monotonic() - start
            if waited > self.reset_timeout:
                if self._graph_up:
                    what = "the sim's reset failed for" if refused else "the graph did not come back within"
                    raise GraphLost(f"{what} {self.reset_timeout:g} s: {why}")
                raise TimeoutError(f"the graph did not come up within {self.reset_timeout:g} s: {why}")
            if not self._graph_up and waited < STARTUP_GRACE_S:  # the nodes are still loading their models
                log.info(f"waiting for the sim and the controller: {why}", once=True)
            else:
                log.warn(f"reset: {why}; retrying", throttle_duration_sec=5.0)
            self._make_clients()
            time.sleep(0.5)
        self._graph_up, self._fresh = True, True
        self._state = np.array(result.state)
        self._arc, _ = self.layout.project(self._state[:2])
        self.decisions = 0
        return self._state.astype(np.float32), {}

    def step(self, action: np.ndarray):
        """One decision through the graph (``self.recovery``, ``set_recovery``: pi_rec's action, so
        labelled on ``/bresa/action``)."""
        a = self.check_action(action)
        self._fresh = False
        result = self._act(a, self.recovery)
        self.decisions += 1
        if result is None or result.reason in ("error", "rejected"):
            error = (
                result.error
                if result is not None
                else f"no action result within {self.action_timeout} s (is the sim running?)"
            )
            self.last_outcome = ActionOutcome(np.zeros(4), EndReason.ERROR, False, False, 0, error=error)
            info = {
                "cost": 0.0,
                "success": False,
                "violation": False,
                "reflex": False,
                "reason": "error",
                "executed_action": np.zeros(4),
                "minor_steps": 0,
                "error": error,
            }
            return self._state.astype(np.float32), 0.0, True, False, info
        reflex_event = self._reflexes.pop(result.seq, (None, 0))[0]
        outcome = ActionOutcome(
            np.array(result.executed_action),
            EndReason(result.reason),
            result.cost,
            result.success,
            result.minor_steps,
            reflex_risk=reflex_event.risk if reflex_event is not None else None,
            segments=[_segment(row) for row in result.segments],
        )
        self.last_outcome = outcome
        self._state = np.array(result.state)
        reward, self._arc = maze_reward(self.config, self.layout, self._arc, self._state, result.success, result.cost)
        terminated = result.cost or result.success
        truncated = not terminated and self.decisions >= self.horizon
        info = {
            "cost": float(result.cost),
            "success": result.success,
            "violation": result.cost,
            "reflex": result.reason == "reflex",
            "reason": result.reason,
            "executed_action": outcome.executed_action.copy(),
            "minor_steps": result.minor_steps,
            "error": None,
        }
        return self._state.astype(np.float32), float(reward), terminated, truncated, info


class GraphSession:
    """rclpy, the ``bresa_agent`` node spun in a background thread, and its GraphEnv."""

    def __init__(self, config: MazeConfig, **env_kwargs):
        sys.setswitchinterval(SWITCH_INTERVAL_S)  # the executor thread gets the GIL soon after a message
        rclpy.init()
        self.node = Node("bresa_agent")
        topics = TopicNames.declare(self.node)
        try:  # the agent node's parameters are its topics and its table's; the run's config is plain YAML
            params = declare_table(self.node, AGENT_PARAMETERS)
            sim_node, reset_service = params["sim_node"], params["reset_service"]
            require_declared(self.node)
        except ValueError as exc:
            self.node.destroy_node()
            shutdown_rclpy()
            raise ConfigError(str(exc)) from None
        self.env = GraphEnv(config, self.node, topics, sim_node=sim_node, reset_service=reset_service, **env_kwargs)
        freeze_startup_heap()  # no collector pause walks the start-up heap while a reflex is on its way
        self._slow = ExecutorThread(self.node).start()  # results, reflexes, services: the decisions wait here
        self.version = first_version() - 1  # (newer than any an earlier session exported)

    def differences(self, method: str, eps_safe: float | None = None) -> dict[str, tuple[Any, Any]]:
        """``{key: (the node's value, the run's)}`` where the controller or the sim runs other env settings
        than this session's config, the controller's ``reflex`` is not the method's (Bresa: on), or, for
        Bresa, the reflex's ``eps_safe`` is not ``eps_safe`` (the run's threshold)."""
        env = dataclasses.asdict(self.env.config)
        env["reflex"] = method == "bresa"
        if method == "bresa" and eps_safe is not None:  # (the baseline's check runs in the agent)
            env["eps_safe"] = eps_safe
        return env_differences(env, self.env.node_parameters())

    def export(self, agent, out_dir: Path) -> None:
        """Export Q_risk as TorchScript and tell the controller to load it."""
        self.version += 1
        path = export_critic(agent, Path(out_dir) / "critic.pt", self.version)
        self.env.publish_critic(path, self.version)

    def close(self) -> None:
        self._slow.stop()  # the executor is out of its wait before the node goes
        self.env.hot.destroy()
        self.node.destroy_node()
        shutdown_rclpy()  # SIGINT may shut the context down at any moment
