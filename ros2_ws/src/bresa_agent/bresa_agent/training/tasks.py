"""The task registry: how to build each task's env and collect its offline data."""

from __future__ import annotations

import numpy as np

from bresa_agent.config import OfflineConfig, RunConfig
from bresa_agent.learning.offline_data import OfflineData, collect_maze, collect_nav
from bresa_sim.cmdp import ReflexiveEnv
from bresa_sim.maze import MazeEnv
from bresa_sim.nav import NavEnv

ENVS = {"nav": NavEnv, "maze": MazeEnv}
COLLECTORS = {"nav": collect_nav, "maze": collect_maze}


def make_env(run: RunConfig) -> ReflexiveEnv:
    if run.task not in ENVS:
        raise ValueError(f"unknown task {run.task!r}")
    return ENVS[run.task](run.env)


def collect_offline(run: RunConfig, env: ReflexiveEnv, cfg: OfflineConfig, rng: np.random.Generator) -> OfflineData:
    if run.task not in COLLECTORS:
        raise ValueError(f"unknown task {run.task!r}")
    return COLLECTORS[run.task](env, cfg, rng)
