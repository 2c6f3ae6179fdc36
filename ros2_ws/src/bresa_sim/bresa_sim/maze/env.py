"""The contact-rich maze exploration CMDP (Sec. IV-A.2, IV-B.2) with the paper's control loop.

State (12-D): peg tip position (3), linear velocity (3), measured force (3) and torque (3) of the F/T
sensor (world axes). Action (4-D): dp = (dx, dy) in [-a_max, a_max]^2 and the stiffness K1, K2 in
[300, 1000] N/m along and across the motion. A decision runs the trajectory controller: the reference
moves linearly from the tip position at the start of the action to its target at ``speed`` while the
Cartesian impedance law (Eq. 2) tracks it at 1 kHz, until the tip is within ``tolerance`` of the target
or ``action_time`` has passed (the target may lie behind a wall). Each 1 ms tick is one minor action
a_hat = (the reference's displacement over the next ``minor_action_size`` of path, K1, K2), so Bresa's
reflex checks Q_risk(s_hat, a_hat) at the control rate. The constraint is c = 1 when the measured
contact force exceeds ``force_limit`` (30 N).

Reward (SRL-VIC's is not public; ours): progress along the channel centerline in units of a_max,
``progress_reward * (arc(p') - arc(p)) / a_max``, minus ``time_penalty`` per decision, plus
``success_bonus`` when the peg reaches the goal region, minus ``violation_penalty`` on the decision that
violates the constraint (0 by default: without it the reward does not see a violation).

A reflex takes no control ticks by default: the next decision starts from the state it stopped at. On the
robot the controller node holds the pose from the reflex's tick until the next action arrives (one decision
of the agent, in real time); ``reflex_hold_ticks`` runs that hold here, as many ticks of it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Iterator

import gymnasium as gym
import numpy as np

from bresa_core.control_loop import ActionOutcome, ControlLoop, MinorResult
from bresa_core.ik import solve_ik
from bresa_core.impedance import CartesianImpedance, ImpedanceConfig
from bresa_core.robot_model import ToolConfig, load_pinocchio
from bresa_core.trajectory_controller import TrajectoryConfig, TrajectoryController
from bresa_sim.cmdp import OFF_BY_DEFAULT, REFLEX_ONLY, REWARD_ONLY, ReflexiveEnv
from bresa_sim.maze.layout import MazeLayout
from bresa_sim.maze.physics import FT_TIME_CONSTANT, MazePhysics, Pushes, SimulationError, check_ft_time_constant
from bresa_sim.maze.scene import SCENE_VERSION, TIMESTEP, home_pose
from bresa_sim.rendering import RENDER_FPS, RENDER_MODES, Path2D, check_render, render_off_warning

_TRAJECTORY = TrajectoryConfig()
"""The controller's defaults: how an action executes is the controller's to say, on the robot as here."""


@dataclass(frozen=True)
class MazeConfig:
    """Parameters of the maze task; the paper's values are the defaults (Sec. IV-B.2). The execution fields
    (kz, kr, speed, tolerance, minor_action_size, minor_action) are ``TrajectoryConfig``'s, given to it by
    ``trajectory_config()``."""

    a_max: float = 0.03
    """Largest |dx|, |dy| of an action (m) (Sec. IV-B.2: a_max = 0.03 m)."""
    stiffness_min: float = 300.0
    """Lower bound of K1, K2 (N/m) (Sec. IV-B.2)."""
    stiffness_max: float = 1000.0
    """Upper bound of K1, K2 (N/m) (Sec. IV-B.2)."""
    kz: float = _TRAJECTORY.kz
    """Fixed translational stiffness along z (N/m) (Sec. IV-B.2: 750)."""
    kr: tuple[float, ...] = _TRAJECTORY.kr
    """Fixed rotational stiffness (Nm/rad) (Sec. IV-B.2: diag(100, 100, 0))."""
    force_limit: float = 30.0
    """Constraint: contact force magnitude above this is a violation (N) (Sec. IV-B.2), as the F/T sensor
    measures it."""
    ft_time_constant: float = FT_TIME_CONSTANT
    """Time constant of the F/T sensor's low-pass filter (s); 0: raw (``bresa_sim.maze.physics``: why)."""
    horizon: int = 300
    """Decisions per episode H (Sec. IV-B.2)."""
    speed: float = _TRAJECTORY.speed
    """Speed of the linear reference (m/s); not given in the paper."""
    tolerance: float = _TRAJECTORY.tolerance
    """An action ends when the tip is within this of its target (m)."""
    action_time: float = 0.75
    """Time limit of one action (s): the target may lie behind a wall."""
    minor_action_size: float = _TRAJECTORY.minor_action_size
    """Path length of the reference segment that forms a minor action a_hat (m)."""
    minor_action: str = field(default=_TRAJECTORY.minor_action, metadata=REFLEX_ONLY)
    """a_hat's (dx, dy): ``reference`` (the reference's next stretch, the paper's) or ``from_tip`` (from
    the tip to the reference that far ahead); ``TrajectoryConfig.minor_action`` says why. Reflex only: the
    offline data does not depend on it."""
    randomize_spheres: bool = True
    """Random sphere positions at each reset (else the layout's defaults)."""
    progress_reward: float = 1.0
    """Reward per a_max of progress along the centerline."""
    time_penalty: float = 0.05
    """Reward subtracted per decision."""
    success_bonus: float = 10.0
    """Reward added on reaching the goal region."""
    layout: str = "maze_layout.yaml"
    """Maze YAML: a path or a file name in bresa_sim/config."""
    push_force: float = field(default=0.0, metadata=OFF_BY_DEFAULT)
    """Random pushes on the peg, like the stick of the paper's real-world test (not in its simulation):
    the horizontal force (N), in a random direction; 0: none (``bresa_sim.maze.physics.Pushes``)."""
    push_rate: float = field(default=0.5, metadata=OFF_BY_DEFAULT)
    """Pushes per second of simulated time (Poisson), with ``push_force`` > 0."""
    push_duration: float = field(default=0.2, metadata=OFF_BY_DEFAULT)
    """How long each push lasts (s)."""
    violation_penalty: float = field(default=0.0, metadata=REWARD_ONLY)
    """Reward subtracted on the decision that violates the constraint (ours, as the rest of the reward; 0:
    none). Not in the offline data's cache key (``cmdp.REWARD_ONLY``): its learners never read the reward."""
    reflex_hold_ticks: int = field(default=0, metadata=REFLEX_ONLY)
    """Control ticks a reflex holds the pose for before the next decision, as the controller node does from
    the reflex's tick until the next action arrives (``TrajectoryController.hold``: the last action's
    stiffness, no constraint check, as between the node's actions); 0: none, the state stays frozen. The
    decision's observation and reward are those of the reflex's tick, as the node's action result reports
    them; the next action starts from the held state. In-process only: the node graph holds in real time."""

    def __post_init__(self) -> None:
        for name in ("a_max", "force_limit", "action_time"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        check_ft_time_constant(self.ft_time_constant)
        self.trajectory_config()  # checks speed, tolerance, minor_action_size, minor_action, kz, kr
        if not 0 < self.stiffness_min < self.stiffness_max:
            raise ValueError(f"need 0 < stiffness_min < stiffness_max, got {self.stiffness_min}, {self.stiffness_max}")
        if self.horizon < 1:
            raise ValueError(f"horizon must be >= 1, got {self.horizon}")
        if not self.violation_penalty >= 0:
            raise ValueError(f"violation_penalty must be >= 0, got {self.violation_penalty}")
        if self.reflex_hold_ticks < 0:
            raise ValueError(f"reflex_hold_ticks must be >= 0, got {self.reflex_hold_ticks}")
        if not self.a_max <= 1.0:  # (the action space is float32; the maze is a few cm wide)
            raise ValueError(f"a_max must be <= 1 m, got {self.a_max}")
        if self.minor_action_size > self.a_max:
            raise ValueError(f"minor_action_size must be <= a_max={self.a_max}, got {self.minor_action_size}")
        self.pushes()  # checks push_force, push_rate, push_duration

    def load_layout(self) -> MazeLayout:
        return MazeLayout.load(self.layout)

    @property
    def physics_version(self) -> int:
        """The scene's ``SCENE_VERSION`` (not a setting: data collected on another version differs)."""
        return SCENE_VERSION

    def pushes(self) -> Pushes:
        return Pushes(self.push_force, self.push_rate, self.push_duration)

    def trajectory_config(self) -> TrajectoryConfig:
        """How the controller executes this task's actions, at the scene's 1 kHz."""
        return TrajectoryConfig(
            speed=self.speed,
            tolerance=self.tolerance,
            minor_action_size=self.minor_action_size,
            minor_action=self.minor_action,
            kz=self.kz,
            kr=tuple(self.kr),
            dt=TIMESTEP,
        )


ACTION_FIELDS = ("dx", "dy", "K1", "K2")


def maze_spaces(c: MazeConfig, layout: MazeLayout) -> tuple[gym.spaces.Box, gym.spaces.Box]:
    """(action space (dx, dy, K1, K2), observation space (12-D state)); the observation box sets the
    normalization of the networks (force up to twice the limit, velocity 0.5 m/s, torque 5 Nm)."""
    action = gym.spaces.Box(
        np.array([-c.a_max, -c.a_max, c.stiffness_min, c.stiffness_min], np.float32),
        np.array([c.a_max, c.a_max, c.stiffness_max, c.stiffness_max], np.float32),
    )
    low, high = layout.bounds()
    f_max, t_max, v_max = 2.0 * c.force_limit, 5.0, 0.5
    obs = gym.spaces.Box(
        np.array(
            [low[0], low[1], layout.floor_z - 0.02, -v_max, -v_max, -v_max, *[-f_max] * 3, *[-t_max] * 3], np.float32
        ),
        np.array([high[0], high[1], layout.floor_z + 0.1, v_max, v_max, v_max, *[f_max] * 3, *[t_max] * 3], np.float32),
    )
    return action, obs


def maze_reward(
    c: MazeConfig, layout: MazeLayout, arc_before: float, position: np.ndarray, success: bool, cost: bool = False
) -> tuple[float, float]:
    """(reward, arc length now): progress along the centerline per a_max, minus the time penalty, plus
    the success bonus, minus the violation penalty where ``cost`` (the module docstring's reward)."""
    arc, _ = layout.project(position[:2])
    reward = c.progress_reward * (arc - arc_before) / c.a_max - c.time_penalty + (c.success_bonus if success else 0.0)
    return (reward - c.violation_penalty if cost else reward), arc


class MazeEnv(ReflexiveEnv):
    """Gymnasium-compatible maze CMDP (``Bresa/Maze-v0``); ``info["cost"]`` is the constraint c.
    ``render_mode="rgb_array"``: ``render()`` gives the scene and the tip's path of this episode, ``height``
    x ``width`` pixels (``bresa_sim.maze.render``: MuJoCo's renderer, or matplotlib without GL)."""

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": RENDER_FPS}
    action_fields = ACTION_FIELDS
    force_in_state = slice(6, 9)

    def __init__(
        self,
        config: MazeConfig | None = None,
        record: bool = False,
        tool: ToolConfig = ToolConfig(),
        render_mode: str | None = None,
        width: int = 480,
        height: int = 480,
    ):
        super().__init__()
        check_render(render_mode, width, height)
        self.render_mode, self._render_size, self._renderer = render_mode, (width, height), None
        self._path = Path2D(render_mode is not None)
        self.config = c = config or MazeConfig()
        self.layout = c.load_layout()
        self.horizon = c.horizon
        self.physics = MazePhysics(self.layout, tool, ft_time_constant=c.ft_time_constant)
        self.q_home, _, self.tip_rotation = home_pose(self.layout, tool)
        self.tip_z = self.layout.floor_z + self.layout.tip_height
        model, data, tip = load_pinocchio(tool)
        self._ik = (model, data, tip)
        self.impedance = CartesianImpedance(
            model, model.createData(), tip, ImpedanceConfig(Kz=c.kz, Kr=tuple(c.kr), dt=TIMESTEP, posture=self.q_home)
        )
        self.controller = TrajectoryController(self.impedance, c.trajectory_config(), self.tip_rotation, self.tip_z)
        """The trajectory controller the controller node runs too."""
        self.action_space, self.observation_space = maze_spaces(c, self.layout)
        self.control_loop = ControlLoop(self, max_minor_steps=int(round(c.action_time / TIMESTEP)), record=record)
        self._state = self.controller.state
        self._views = self.physics.views()
        self._force_limit = c.force_limit
        self.error: str | None = None
        """Why the simulation stopped, after an unstable step (the episode ends)."""

    # -- plant hooks (bresa_core.control_loop.Plant) ------------------------------------------
    def state(self) -> np.ndarray:
        """s_hat: tip position, velocity, F/T wrench (12,), world axes."""
        return self._state

    def position(self) -> np.ndarray:
        return self._state[:3]

    def _observe(self) -> None:
        """Kinematics of this tick (Pinocchio, as the controller node computes them) and the F/T reading."""
        self.controller.observe(*self._views)

    def intermediate_action(self, action: np.ndarray) -> Iterator[np.ndarray]:
        """One minor action per 1 ms tick until the tip is within ``tolerance`` of the target."""
        return self.controller.minor_actions(action)

    def execute_action(self, minor_action: np.ndarray) -> MinorResult:
        """One control tick: impedance torque toward the next reference point, one MuJoCo step."""
        controller = self.controller
        try:
            self.physics.step(controller.command())
        except SimulationError as exc:
            self.error = str(exc)
            return MinorResult(cost=False, success=False, error=self.error)
        controller.observe(*self._views)  # ``_observe``
        s = self._state.tolist()  # floats: at 1 kHz, numpy's sum, norm and scalars cost microseconds each
        if not math.isfinite(sum(s)) and not np.isfinite(self._state).all():  # (a sum is inf also on overflow)
            self.error = f"non-finite state at t={self.physics.time:.3f} s"
            return MinorResult(cost=False, success=False, error=self.error)
        cost = math.hypot(s[6], s[7], s[8]) > self._force_limit  # |F| of s[6:9]
        return MinorResult.of(cost, self.layout.at_goal(s))

    @property
    def push_log(self) -> list[tuple[float, float, float, float]]:
        """This episode's random pushes (``env.push_force``): (time s, fx N, fy N, duration s) rows."""
        return self.physics.push_log

    def executed_action(self, action: np.ndarray, start_position: np.ndarray) -> np.ndarray:
        """a' = (p_{k+1} - p_k in x, y; K1, K2) (Sec. III-C), within the action bounds."""
        return self.controller.executed_action(action, start_position, self.config.a_max)

    # -- CMDP ---------------------------------------------------------------------------------------
    def check_action(self, action: np.ndarray) -> np.ndarray:
        """The action as floats; ValueError naming the field when out of bounds or not finite."""
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != (4,):
            raise ValueError(f"maze action must be (dx, dy, K1, K2), got shape {a.shape}: {a.tolist()}")
        low, high = self.action_space.low.astype(np.float64), self.action_space.high.astype(np.float64)
        for i, name in enumerate(ACTION_FIELDS):
            if not math.isfinite(a[i]):
                raise ValueError(f"action {name} must be finite, got {a[i]}")
            tol = 1e-6 * max(1.0, abs(high[i]))
            if not low[i] - tol <= a[i] <= high[i] + tol:
                unit = "N/m" if name.startswith("K") else "m"
                raise ValueError(f"action {name} = {a[i]:g} {unit} is outside [{low[i]:g}, {high[i]:g}]")
        return np.clip(a, low, high)

    def reward(self, action: np.ndarray, outcome: ActionOutcome) -> float:
        reward, self._arc = maze_reward(self.config, self.layout, self._arc, self._state, outcome.success, outcome.cost)
        return reward

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """The peg at the start (``home``), or at ``options["start"]`` (x, y) (offline data collection);
        spheres at random places in the channel when ``randomize_spheres``."""
        super().reset(seed=seed)
        options = options or {}
        q = None
        if "start" in options:
            xy = np.asarray(options["start"], dtype=np.float64)
            if xy.shape != (2,) or not self.layout.in_channel(xy, margin=0.0):
                raise ValueError(f"start {xy.tolist()} must be an (x, y) inside the maze channel")
            model, data, tip = self._ik
            q = solve_ik(model, data, tip, np.array([xy[0], xy[1], self.tip_z]), self.tip_rotation, self.q_home)
        avoid = options.get("start", self.layout.start)
        spheres = (
            self.layout.sphere_positions(self.np_random, avoid=avoid, clearance=0.03)
            if self.config.randomize_spheres
            else None
        )
        self.physics.reset(q=q, spheres=spheres)
        if self.config.push_force > 0:  # (no draw otherwise: the episodes stay those of an env without pushes)
            self.physics.start_pushes(self.config.pushes(), self.np_random)
        self.controller.reset()
        self.error = None
        self.decisions = 0
        self._observe()
        self._arc, _ = self.layout.project(self._state[:2])
        self._path.restart(self._state)
        return self._state.astype(np.float32), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = super().step(action)
        self._path.add(self._state)
        if info["reflex"] and self.config.reflex_hold_ticks > 0 and (error := self._hold()) is not None:
            info["error"], terminated, truncated = error, True, False
        return obs, reward, terminated, truncated, info

    def _hold(self) -> str | None:
        """``reflex_hold_ticks`` ticks of the controller node's hold after a reflex (``_finish``: ``hold()``,
        then its command at the reflex's tick and at each tick until the next action); the plant's error, if
        the simulation fails in them."""
        controller = self.controller
        controller.hold()
        for _ in range(self.config.reflex_hold_ticks):
            try:
                self.physics.step(controller.command())
            except SimulationError as exc:
                self.error = str(exc)
                return self.error
            controller.observe(*self._views)
        if not np.isfinite(self._state).all():
            self.error = f"non-finite state at t={self.physics.time:.3f} s"
            return self.error
        return None

    # -- rendering ----------------------------------------------------------------------------------
    def render(self) -> np.ndarray | None:
        """(height, width, 3) uint8 frame of the scene and the tip's path so far; None (and Gymnasium's
        warning) without a render mode."""
        if self.render_mode is None:
            render_off_warning(self)
            return None
        if self._renderer is None:
            from bresa_sim.maze.render import MazeRenderer

            self._renderer = MazeRenderer(self.physics.model, self.layout, *self._render_size)
        tip = self.physics.ee_position()
        path = self._path.xy() if self._path.points else tip[:2].reshape(1, 2)
        return self._renderer.render(self.physics.data, tip, self.physics.sphere_positions(), path)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        super().close()
