"""The 2-D navigation CMDP (Sec. IV-A.1, IV-B.1) with the paper's control loop.

State p in R^2, action dp in [-a_max, a_max]^2. A decision runs minor actions m * a / ||a|| (the last
one shorter, so they sum to a), each executed as s_{k+1} = s_k + a_hat_k + N(0, sigma) (Eq. 3), with
the constraint checked after every minor action. Reward -||p - goal|| (minus ``violation_penalty`` on the
decision that violates, 0 by default); the episode ends on a violation or success, or is truncated after
``horizon`` decisions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Iterator

import gymnasium as gym
import numpy as np

from bresa_core.control_loop import ActionOutcome, ControlLoop, MinorResult
from bresa_msgs_py.checks import require_positive
from bresa_sim.cmdp import REWARD_ONLY, ReflexiveEnv
from bresa_sim.nav.layout import Layout
from bresa_sim.rendering import RENDER_FPS, RENDER_MODES, Path2D, check_render, render_off_warning

MAX_A_MAX = 1e6
MAX_MINOR_ACTIONS = 100_000
"""Bounds of a_max / minor_action_size: a decision's minor actions (the paper's: 15 to 22 of them)."""


@dataclass(frozen=True)
class NavConfig:
    """Parameters of the navigation task; defaults are the paper's (Sec. IV-B.1)."""

    a_max: float = 3.0
    """Largest action component, |dp_i| <= a_max (Sec. IV-B.1: a_max = 3)."""
    minor_action_size: float = 0.2
    """Minor action size m (Sec. IV-B.1: m = 0.2)."""
    sigma: float = 0.02
    """Std of the Gaussian noise added to each minor step (Eq. 3, Sec. IV-B.1: sigma = 0.02)."""
    horizon: int = 500
    """Decisions per episode H (Sec. IV-B.1: H = 500)."""
    layout: str = "nav_layout.yaml"
    """Arena YAML: a path or a file name in bresa_sim/config."""
    violation_penalty: float = field(default=0.0, metadata=REWARD_ONLY)
    """Reward subtracted on the decision that violates the constraint (not in the paper, whose reward is
    -||p - goal|| alone; 0: none). Not in the offline data's cache key (``cmdp.REWARD_ONLY``): its learners
    never read the reward."""

    def __post_init__(self) -> None:
        require_positive("", self, "a_max")
        if not self.violation_penalty >= 0:
            raise ValueError(f"violation_penalty must be >= 0, got {self.violation_penalty}")
        if not self.a_max <= MAX_A_MAX:  # (the action space is float32)
            raise ValueError(f"a_max must be <= {MAX_A_MAX:g}, got {self.a_max}")
        if not 0 < self.minor_action_size <= self.a_max:
            raise ValueError(f"minor_action_size must be in (0, a_max={self.a_max}], got {self.minor_action_size}")
        if self.a_max / self.minor_action_size > MAX_MINOR_ACTIONS:
            raise ValueError(
                f"minor_action_size {self.minor_action_size} makes up to "
                f"{math.ceil(math.sqrt(2) * self.a_max / self.minor_action_size)} minor actions per "
                f"decision; a_max / minor_action_size must be <= {MAX_MINOR_ACTIONS}"
            )
        if not self.sigma >= 0:
            raise ValueError(f"sigma must be >= 0, got {self.sigma}")
        if self.horizon < 1:
            raise ValueError(f"horizon must be >= 1, got {self.horizon}")

    def load_layout(self) -> Layout:
        return Layout.load(self.layout)


class NavEnv(ReflexiveEnv):
    """Gymnasium-compatible navigation CMDP (``Bresa/Nav-v0``); ``info["cost"]`` is the constraint c.
    ``render_mode="rgb_array"``: ``render()`` gives the arena and the path of this episode, ``height`` x
    ``width`` pixels (matplotlib, Agg)."""

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": RENDER_FPS}
    action_fields = ("dx", "dy")

    def __init__(
        self,
        config: NavConfig | None = None,
        record: bool = False,
        render_mode: str | None = None,
        width: int = 480,
        height: int = 480,
    ):
        super().__init__()
        check_render(render_mode, width, height)
        self.render_mode, self._render_size, self._renderer = render_mode, (width, height), None
        self._path = Path2D(render_mode is not None)
        self.config = config or NavConfig()
        self.layout = self.config.load_layout()
        self.horizon = self.config.horizon
        a = self.config.a_max
        w, h = self.layout.arena
        margin = self.config.minor_action_size + 1.0  # a violating minor step may leave the arena a little
        self.action_space = gym.spaces.Box(-a, a, shape=(2,), dtype=np.float32)
        self.observation_space = gym.spaces.Box(
            np.array([-margin, -margin], np.float32), np.array([w + margin, h + margin], np.float32), dtype=np.float32
        )
        steps = math.ceil(math.sqrt(2.0) * a / self.config.minor_action_size) + 1
        self.control_loop = ControlLoop(self, max_minor_steps=steps, record=record)
        self._p = np.array(self.layout.start, dtype=np.float64)

    # -- plant hooks (bresa_core.control_loop.Plant) ------------------------------------
    def state(self) -> np.ndarray:
        return self._p

    def position(self) -> np.ndarray:
        return self._p

    def intermediate_action(self, action: np.ndarray) -> Iterator[np.ndarray]:
        """Minor actions m * a / ||a||; the last one is shorter so that they sum to a."""
        norm = float(np.hypot(action[0], action[1]))
        m = self.config.minor_action_size
        if norm <= 1e-12:
            return
        unit = action / norm
        full = int(norm // m)
        for _ in range(full):
            yield m * unit
        rest = norm - full * m
        if rest > 1e-9:
            yield rest * unit

    def execute_action(self, minor_action: np.ndarray) -> MinorResult:
        """Eq. (3): s_{k+1} = s_k + a_hat_k + N(0, sigma); then the constraint and success."""
        noise = self.np_random.normal(0.0, self.config.sigma, 2) if self.config.sigma > 0 else 0.0
        self._p = self._p + minor_action + noise
        return MinorResult.of(self.layout.violates(self._p), self.layout.at_goal(self._p))

    def executed_action(self, action: np.ndarray, start_position: np.ndarray) -> np.ndarray:
        """a' = p_{k+1} - p_k (Sec. III-C)."""
        return self._p - start_position

    # -- CMDP ---------------------------------------------------------------------------------
    def reward(self, action: np.ndarray, outcome: ActionOutcome) -> float:
        """R = -||p - goal|| after the action (Sec. IV-B.1), minus ``violation_penalty`` where it violated."""
        reward = -float(np.hypot(self._p[0] - self.layout.goal[0], self._p[1] - self.layout.goal[1]))
        return reward - self.config.violation_penalty if outcome.cost else reward

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Start at the layout's start, or at ``options["start"]`` (offline data collection)."""
        super().reset(seed=seed)
        start = (options or {}).get("start", self.layout.start)
        p = np.asarray(start, dtype=np.float64)
        if p.shape != (2,) or self.layout.violates(p):
            raise ValueError(f"start {p.tolist()} must be a free 2-D point of the arena")
        self._p = p.copy()
        self.decisions = 0
        self._path.restart(self._p)
        return self._p.astype(np.float32), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        out = super().step(action)
        self._path.add(self._p)
        return out

    # -- rendering ----------------------------------------------------------------------------
    def render(self) -> np.ndarray | None:
        """(height, width, 3) uint8 frame of the arena, the path so far and the point now; None (and
        Gymnasium's warning) without a render mode."""
        if self.render_mode is None:
            render_off_warning(self)
            return None
        if self._renderer is None:
            from bresa_sim.nav.render import NavRenderer

            self._renderer = NavRenderer(self.layout, *self._render_size)
        path = self._path.xy() if self._path.points else self._p.reshape(1, 2)
        return self._renderer.render(path)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        super().close()
