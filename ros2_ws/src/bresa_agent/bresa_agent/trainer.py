"""Training one seed: offline data, pretraining, online episodes, metrics and checkpoints.

The run directory of a seed holds ``episodes.csv`` (a row per episode), ``checkpoint.pt`` (policies,
critic, optimizers, replay buffers and every RNG state, written atomically), TensorBoard scalars in
``tb/`` and recorded trajectories in ``trajectories/``. With ``resume`` the seed continues from its
checkpoint and gives the same results as an uninterrupted run.
"""
from __future__ import annotations

import time
from pathlib import Path
from typing import Any, Callable

import numpy as np
import torch

from bresa_agent import atomic
from bresa_agent.agent import Agent, Normalizer
from bresa_agent.config import RunConfig
from bresa_agent.loops import EpisodeStats, run_episode
from bresa_agent.tasks import collect_offline, make_env

CSV_FIELDS = list(EpisodeStats(0).row())  # the columns of episodes.csv, in EpisodeStats.row() order
Progress = Callable[[dict[str, Any]], None]


def build_agent(run: RunConfig, env, rng: np.random.Generator) -> Agent:
    space = env.observation_space
    norm = Normalizer(space.low, space.high, env.action_space.high)
    return Agent(run.agent, norm, space.shape[0], env.action_space.shape[0], rng)


def _summary(seed: int, rows: list[dict], wall_s: float) -> dict[str, Any]:
    return {"seed": seed, "episodes": len(rows), "successes": sum(r["success"] for r in rows),
            "violations": sum(r["violation"] for r in rows), "reflexes": sum(r["reflexes"] for r in rows),
            "wall_s": round(wall_s, 2)}


def train_seed(run: RunConfig, seed: int, seed_dir: Path, resume: bool = False,
               progress: Progress | None = None) -> dict[str, Any]:
    """Train one seed to ``run.episodes`` episodes; returns its summary row."""
    progress = progress or (lambda msg: None)
    seed_dir = Path(seed_dir)
    ckpt_path = seed_dir / "checkpoint.pt"
    rng = np.random.default_rng(seed)
    torch.manual_seed(seed)
    env = make_env(run)
    env.reset(seed=seed)
    agent = build_agent(run, env, rng)
    rows: list[dict] = []
    wall_s = 0.0
    started = time.perf_counter()
    if resume and ckpt_path.is_file():
        ckpt = torch.load(ckpt_path, weights_only=False)
        agent.load_state_dict(ckpt["agent"])
        rng.bit_generator.state = ckpt["rng"]
        env.np_random.bit_generator.state = ckpt["env_rng"]
        torch.set_rng_state(ckpt["torch_rng"])
        rows, wall_s = ckpt["rows"], ckpt["wall_s"]
        offline_info = ckpt["offline"]
    else:
        progress({"seed": seed, "phase": "offline data"})
        offline = collect_offline(run, env, run.offline, rng)
        agent.add_offline(offline.data)
        offline_info = {"tuples": len(offline), "violations": offline.violations, "attempted": offline.attempted,
                        "minorized": offline.minorized}
        progress({"seed": seed, "phase": "pretrain"})
        offline_info.update(agent.pretrain(run.agent.pretrain_steps))
    from tensorboardX import SummaryWriter  # imported here: workers that only evaluate do not need it

    writer = SummaryWriter(str(seed_dir / "tb"), purge_step=len(rows) + 1 if rows else None)
    if not rows:
        for key, value in offline_info.items():
            writer.add_scalar(f"offline/{key}", value, 0)
    totals = {k: sum(r[k] for r in rows) for k in ("success", "violation", "reflexes")}
    progress({"seed": seed, "phase": "train", "episode": len(rows), **totals})
    try:
        for episode in range(len(rows) + 1, run.episodes + 1):
            record = episode in (1, run.episodes)
            losses: dict[str, list[float]] = {}
            stats = run_episode(env, agent, run.reflex, run.agent.eps_safe, episode, record=record, losses=losses)
            rows.append(stats.row())
            for k in totals:
                totals[k] += rows[-1][k]
            _log_episode(writer, stats, totals, losses)
            if record:
                atomic.write_text(seed_dir / "trajectories" / f"episode_{episode}.csv", _trajectory_csv(stats))
            atomic.write_csv(seed_dir / "episodes.csv", rows, CSV_FIELDS)
            if episode % run.checkpoint_every == 0 or episode == run.episodes:
                elapsed = wall_s + time.perf_counter() - started
                atomic.torch_save(ckpt_path, {
                    "episode": episode, "rows": rows, "agent": agent.state_dict(), "rng": rng.bit_generator.state,
                    "env_rng": env.np_random.bit_generator.state, "torch_rng": torch.get_rng_state(),
                    "wall_s": elapsed, "offline": offline_info})
            progress({"seed": seed, "phase": "train", "episode": episode, **totals})
    finally:
        writer.close()
    wall_s += time.perf_counter() - started
    return _summary(seed, rows, wall_s)


def _log_episode(writer, stats: EpisodeStats, totals: dict[str, int], losses: dict[str, list[float]]) -> None:
    step = stats.episode
    for key, value in stats.row().items():
        if key != "episode":
            writer.add_scalar(f"episode/{key}", value, step)
    writer.add_scalar("cumulative/successes", totals["success"], step)
    writer.add_scalar("cumulative/violations", totals["violation"], step)
    for key, values in losses.items():
        writer.add_scalar(key, float(np.mean(values)), step)


def _trajectory_csv(stats: EpisodeStats) -> str:
    lines = ["x,y,risk,recovery,decision"]
    lines += [f"{x:.5f},{y:.5f},{r:.5f},{int(rec)},{d}" for x, y, r, rec, d in stats.trajectory]
    return "\n".join(lines) + "\n"
