"""Offline data for pretraining Q_risk and pi_rec, with minorization (Sec. III-C, IV-B.1a, IV-B.2a).

Tuples [s, a, s', c] are collected from random start points, up to ``max_consecutive`` actions per
start, stopping at a violation. Safe tuples are discarded once they would push the share of
violations below ``min_violation_share``. Minorization biases the sizes toward the minor actions the
critic later sees in the control loop:

- nav: ||a|| ~ U(0, a_max) in a uniform direction, scaled to the minor action size m with probability
  ``minorization`` (Sec. IV-B.1a);
- maze: starts in five areas of the channel, K1, K2 ~ U(300, 1000), direction ~ U(-pi, pi),
  ||dp|| ~ Exp(lambda) * a_max with values over a_max discarded (Sec. IV-B.2a).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bresa_agent import worker_sigint
from bresa_agent.config import OfflineConfig
from bresa_agent.learning.replay_buffer import Transition
from bresa_sim.maze import MazeEnv
from bresa_sim.nav import NavEnv


@dataclass
class OfflineData:
    """The collected tuples (env units) and how they were obtained."""

    data: Transition
    attempted: int
    """Tuples executed, including the safe ones discarded."""
    minorized: int
    """Actions scaled to the minor action size (among the kept tuples)."""

    @property
    def violations(self) -> int:
        return int(self.data.cost.sum())

    def __len__(self) -> int:
        return len(self.data.reward)


def nav_action(env: NavEnv, cfg: OfflineConfig, rng: np.random.Generator) -> tuple[np.ndarray, bool]:
    """An offline nav action: ||a|| ~ U(0, a_max), direction ~ U(-pi, pi); minorized with prob. ``minorization``."""
    a_max = env.config.a_max
    size = rng.uniform(0.0, a_max)
    minorized = bool(rng.random() < cfg.minorization)
    if minorized:
        size = env.config.minor_action_size
    angle = rng.uniform(-np.pi, np.pi)
    return np.clip(size * np.array([np.cos(angle), np.sin(angle)]), -a_max, a_max), minorized


def collect_nav(env: NavEnv, cfg: OfflineConfig, rng: np.random.Generator) -> OfflineData:
    """``cfg.n_tuples`` nav tuples with at least ``cfg.min_violation_share`` violations."""
    return collect(env, cfg, rng, lambda: env.layout.sample_free(rng), lambda: nav_action(env, cfg, rng))


def maze_start(env: MazeEnv, rng: np.random.Generator) -> np.ndarray:
    """A start (x, y) in one of the offline areas: uniform along its stretch of the centerline and across
    the channel, with the peg clear of the walls."""
    layout = env.layout
    area = layout.offline_areas[int(rng.integers(len(layout.offline_areas)))] * layout.length
    arc = rng.uniform(area - layout.offline_area_length / 2, area + layout.offline_area_length / 2)
    free = layout.channel_width / 2 - env.physics.model.geom("peg").size[0] - 0.003
    return layout.point_at(arc, rng.uniform(-free, free))


def maze_action(env: MazeEnv, cfg: OfflineConfig, rng: np.random.Generator) -> tuple[np.ndarray, bool]:
    """||dp|| ~ Exp(lambda) * a_max, redrawn while over a_max; direction ~ U(-pi, pi); K1, K2 ~ U(300, 1000)."""
    c = env.config
    while True:
        size = rng.exponential(1.0 / cfg.exp_lambda) * c.a_max
        if size <= c.a_max:
            break
    angle = rng.uniform(-np.pi, np.pi)
    k1, k2 = rng.uniform(c.stiffness_min, c.stiffness_max, 2)
    dp = np.clip(size * np.array([np.cos(angle), np.sin(angle)]), -c.a_max, c.a_max)
    return np.array([dp[0], dp[1], k1, k2]), False


def collect_maze(env: MazeEnv, cfg: OfflineConfig, rng: np.random.Generator) -> OfflineData:
    """``cfg.n_tuples`` maze tuples from the five offline areas (Sec. IV-B.2a)."""
    return collect(env, cfg, rng, lambda: maze_start(env, rng), lambda: maze_action(env, cfg, rng))


def collect(env, cfg: OfflineConfig, rng: np.random.Generator, sample_start, sample_action) -> OfflineData:
    """Tuples from ``sample_start()`` points, up to ``cfg.max_consecutive`` ``sample_action()`` actions each,
    stopping at a violation; safe tuples discarded to keep ``cfg.min_violation_share`` violations. An
    action whose simulation failed (unstable) is dropped with its start."""
    n = cfg.n_tuples
    safe_cap = n - int(np.ceil(cfg.min_violation_share * n))
    obs_dim, act_dim = env.observation_space.shape[0], env.action_space.shape[0]
    obs, nxt = np.zeros((n, obs_dim)), np.zeros((n, obs_dim))
    act, rew, cost, done = np.zeros((n, act_dim)), np.zeros(n), np.zeros(n), np.zeros(n)
    kept = safe = attempted = minorized = 0
    while kept < n:
        worker_sigint.safe_point()  # a Ctrl-C stops a job between two starts
        env.reset(options={"start": sample_start()})
        for _ in range(cfg.max_consecutive):
            s = env.state().copy()
            a, small = sample_action()
            s_next, r, terminated, _, info = env.step(a)
            attempted += 1
            if info.get("error"):
                break
            c = info["cost"]
            if c or safe < safe_cap:
                obs[kept], act[kept], rew[kept], cost[kept], nxt[kept] = s, a, r, c, s_next
                done[kept] = float(info["success"])
                safe += int(not c)
                minorized += int(small)
                kept += 1
                if kept == n:
                    break
            if terminated:
                break
    return OfflineData(Transition(obs, act, rew, cost, nxt, done), attempted, minorized)
