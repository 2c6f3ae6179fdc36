"""Offline data for pretraining Q_risk and pi_rec, with minorization (Sec. III-C, IV-B.1a).

Tuples [s, a, s', c] are collected from random start points, up to ``max_consecutive`` actions per
start, stopping at a violation. Nav action sizes are uniform up to a_max in a uniform direction, and
with probability ``minorization`` the action is scaled to the minor action size m (the critic later
sees minor actions in the control loop). Safe tuples are discarded once they would push the share of
violations below ``min_violation_share``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bresa_agent.config import OfflineConfig
from bresa_agent.replay_buffer import Transition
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
    """``cfg.n_tuples`` tuples with at least ``cfg.min_violation_share`` violations."""
    n = cfg.n_tuples
    safe_cap = n - int(np.ceil(cfg.min_violation_share * n))
    obs_dim, act_dim = env.observation_space.shape[0], env.action_space.shape[0]
    obs, nxt = np.zeros((n, obs_dim)), np.zeros((n, obs_dim))
    act, rew, cost, done = np.zeros((n, act_dim)), np.zeros(n), np.zeros(n), np.zeros(n)
    kept = safe = attempted = minorized = 0
    while kept < n:
        env.reset(options={"start": env.layout.sample_free(rng)})
        for _ in range(cfg.max_consecutive):
            s = env.state().copy()
            a, small = nav_action(env, cfg, rng)
            s_next, r, terminated, _, info = env.step(a)
            attempted += 1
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
