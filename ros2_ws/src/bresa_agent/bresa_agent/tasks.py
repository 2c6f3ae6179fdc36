"""The task registry: how to build each task's env and collect its offline data."""
from __future__ import annotations

import numpy as np

from bresa_agent.config import OfflineConfig, RunConfig
from bresa_agent.offline_data import OfflineData, collect_nav
from bresa_sim.cmdp import ReflexiveEnv
from bresa_sim.nav import NavEnv


def make_env(run: RunConfig) -> ReflexiveEnv:
    if run.task == "nav":
        return NavEnv(run.env)
    raise ValueError(f"unknown task {run.task!r}")


def collect_offline(run: RunConfig, env: ReflexiveEnv, cfg: OfflineConfig, rng: np.random.Generator) -> OfflineData:
    if run.task == "nav":
        return collect_nav(env, cfg, rng)
    raise ValueError(f"unknown task {run.task!r}")
