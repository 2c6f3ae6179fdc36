"""Gymnasium ids of the two tasks: ``Bresa/Nav-v0`` and ``Bresa/Maze-v0``.

Importing ``bresa_sim`` registers them (``gymnasium.make("bresa_sim:Bresa/Nav-v0")`` imports it for
you). The keywords of ``make`` are the task config's fields (``NavConfig``, ``MazeConfig``) plus
``render_mode`` ("rgb_array"), ``width`` and ``height`` of the frame::

    env = gymnasium.make("Bresa/Maze-v0", horizon=20, action_time=0.1, render_mode="rgb_array")
    env.unwrapped.set_reflex(Reflex(risk, eps_safe))  # Bresa's reflex, kept under any wrapper

Each env truncates at its own ``horizon`` (no ``TimeLimit``: ``max_episode_steps`` is left unset).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import gymnasium as gym

NAV_ID = "Bresa/Nav-v0"
MAZE_ID = "Bresa/Maze-v0"


def _config(cls: type, fields: dict[str, Any]):
    """``cls(**fields)``, or a TypeError that names the unknown keywords and the known ones."""
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(fields) - known)
    if unknown:
        raise TypeError(f"unknown {cls.__name__} field(s) {', '.join(unknown)}; known: {', '.join(sorted(known))}")
    return cls(**fields)


def make_nav(render_mode: str | None = None, width: int = 480, height: int = 480, **fields: Any):
    """The navigation env with ``NavConfig(**fields)`` (``gymnasium.make``'s entry point)."""
    from bresa_sim.nav.env import NavConfig, NavEnv

    return NavEnv(_config(NavConfig, fields), render_mode=render_mode, width=width, height=height)


def make_maze(render_mode: str | None = None, width: int = 480, height: int = 480, **fields: Any):
    """The maze env with ``MazeConfig(**fields)`` (``gymnasium.make``'s entry point)."""
    from bresa_sim.maze.env import MazeConfig, MazeEnv

    return MazeEnv(_config(MazeConfig, fields), render_mode=render_mode, width=width, height=height)


def register_envs() -> None:
    """Register both ids (again: a no-op)."""
    for env_id, entry in ((NAV_ID, "make_nav"), (MAZE_ID, "make_maze")):
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=f"{__name__}:{entry}", disable_env_checker=False)
