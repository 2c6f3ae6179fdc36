"""Training one seed: offline data, pretraining, online episodes, metrics and checkpoints.

The run directory of a seed holds ``episodes.csv`` (a row per episode), on the navigation task
``violations.csv`` (a row per violation: ``training.violations``), ``checkpoint.pt`` (policies, critic,
optimizers, replay buffers and every RNG state, written atomically), TensorBoard scalars in ``tb/`` and
recorded trajectories in ``trajectories/``. With ``resume`` the seed continues from its
checkpoint and gives the same results as an uninterrupted run.
"""

from __future__ import annotations

import dataclasses
import fcntl
import hashlib
import io
import json
import sys
import time
import zipfile
from pathlib import Path
from typing import Any, Callable

import numpy as np
import torch

from bresa_agent import atomic, worker_sigint
from bresa_agent.config import RunConfig
from bresa_agent.learning.agent import Agent, Normalizer
from bresa_agent.learning.offline_data import OfflineData
from bresa_agent.learning.replay_buffer import Transition
from bresa_agent.training.decision_loop import EpisodeStats, run_episode
from bresa_agent.training.run_records import TIMING_KEYS
from bresa_agent.training.tasks import collect_offline, make_env
from bresa_agent.training.violations import FIELDS as VIOLATION_FIELDS
from bresa_agent.training.violations import FILE as VIOLATIONS
from bresa_agent.training.violations import TASKS as VIOLATION_TASKS
from bresa_agent.training.violations import violation_row
from bresa_msgs_py.archive import archive_damage
from bresa_sim.cmdp import EpisodeNotStarted, collection_fields

CSV_FIELDS = list(EpisodeStats(0).row())  # the columns of episodes.csv, in EpisodeStats.row() order
Progress = Callable[[dict[str, Any]], None]


def build_agent(run: RunConfig, env, rng: np.random.Generator) -> Agent:
    space = env.observation_space
    norm = Normalizer(space.low, space.high, env.action_space.low, env.action_space.high)
    return Agent(run.agent, norm, space.shape[0], env.action_space.shape[0], rng)


def offline_dataset(run: RunConfig, env, cache_dir: Path, rng: np.random.Generator) -> OfflineData:
    """The offline tuples of this seed: collected with the seed's ``rng`` (``offline.seed`` unset), or the
    run's shared dataset for ``offline.seed``, collected by the first seed that needs it on an env of its
    own (so the training env's RNG does not depend on which seed collected) and cached atomically in
    ``cache_dir``; the other seeds (and other runs given the same directory) wait on a file lock and load it."""
    cfg = run.offline
    if cfg.seed is None:
        return collect_offline(run, env, cfg, rng)
    layout = dataclasses.asdict(run.env.load_layout())  # its contents: an edited layout file collects anew
    # the maze scene's physics version too (none on nav, whose key stays as it was)
    version = [] if run.physics_version is None else [run.physics_version]
    key = hashlib.sha256(
        json.dumps(
            [run.task, collection_fields(run.env), dataclasses.asdict(cfg), layout, *version],
            sort_keys=True,
            default=np.ndarray.tolist,
        ).encode()
    ).hexdigest()[:12]
    path = Path(cache_dir) / f"{run.task}_{key}.npz"
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path.with_suffix(".lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if path.is_file():
            try:
                return read_offline_cache(path)
            except CACHE_ERRORS as exc:  # (seeded: the same again)
                why = str(exc).splitlines()[0] if str(exc) else "damaged"
                print(
                    f"offline cache {path} is damaged ({type(exc).__name__}: {why}): collecting it again",
                    file=sys.stderr,
                )
        data_env = make_env(run)
        data_env.reset(seed=cfg.seed)
        offline = collect_offline(run, data_env, cfg, np.random.default_rng(cfg.seed))
        write_offline_cache(path, offline)
        return offline


CACHE_ERRORS = (OSError, EOFError, KeyError, ValueError, zipfile.BadZipFile)
"""What ``read_offline_cache`` raises on a file that is not a whole offline dataset."""


def read_offline_cache(path: Path) -> OfflineData:
    """The offline dataset written as ``path`` by ``write_offline_cache``; one of ``CACHE_ERRORS`` where the
    file is not one (damaged, or an .npy of one array)."""
    loaded = np.load(path)
    if not isinstance(loaded, np.lib.npyio.NpzFile):
        raise ValueError("one array, not an offline dataset")
    with loaded as z:
        data = Transition(*(z[name] for name in Transition._fields))
        return OfflineData(data, int(z["attempted"]), int(z["minorized"]))


def write_offline_cache(path: Path, offline: OfflineData) -> None:
    """``offline`` as an .npz at ``path``, atomically: its tuples and how they were obtained."""
    atomic.write_bytes(
        path, _npz_bytes(**offline.data._asdict(), attempted=offline.attempted, minorized=offline.minorized)
    )


class DamagedCheckpoint(ValueError):
    """A ``checkpoint.pt`` that does not load (written atomically, so damaged after it was written)."""


def check_checkpoint(path: Path) -> None:
    """DamagedCheckpoint where ``path`` is not the whole archive ``torch.save`` wrote: truncated, or a record
    whose CRC-32 disagrees (``torch.load`` would load such a file, with other weights). A read of the file,
    nothing unpickled: ``bresa train --resume`` checks every seed's before it starts."""
    why = archive_damage(path)
    if why is not None:
        raise DamagedCheckpoint(f"checkpoint {path} is damaged ({why}); move it away to train the seed from the start")


def load_checkpoint(path: Path) -> dict[str, Any]:
    """A seed's checkpoint, or DamagedCheckpoint naming the file and what to do."""
    check_checkpoint(path)
    try:
        ckpt = torch.load(path, weights_only=False)
    except Exception as exc:  # (torch.load of a damaged file: EOFError, RuntimeError, UnpicklingError, ...)
        why = str(exc).splitlines()[0].split(". ")[0] if str(exc) else "damaged"  # (torch's first sentence)
        raise DamagedCheckpoint(
            f"checkpoint {path} cannot be read ({type(exc).__name__}: {why}); move it away to "
            "train the seed from the start"
        ) from None
    if not isinstance(ckpt, dict) or "agent" not in ckpt:
        raise DamagedCheckpoint(f"checkpoint {path} holds no agent; move it away to train the seed from the start")
    return ckpt


def _npz_bytes(**arrays) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


def _summary(seed: int, rows: list[dict], wall_s: float, timing: dict[str, float] | None) -> dict[str, Any]:
    """A seed's row of summary.json (``timing`` None: not known, a run resumed from an older checkpoint)."""
    return {
        "seed": seed,
        "episodes": len(rows),
        "successes": sum(r["success"] for r in rows),
        "violations": sum(r["violation"] for r in rows),
        "reflexes": sum(r["reflexes"] for r in rows),
        "errors": sum(bool(r["error"]) for r in rows),
        "wall_s": round(wall_s, 2),
        **({key: round(timing[key], 2) for key in TIMING_KEYS} if timing is not None else {}),
    }


def train_seed(
    run: RunConfig,
    seed: int,
    seed_dir: Path,
    resume: bool = False,
    progress: Progress | None = None,
    offline_dir: Path | None = None,
    env=None,
    on_update: Callable[[Agent], None] | None = None,
) -> dict[str, Any]:
    """Train one seed to ``run.episodes`` episodes; returns its summary row. A shared offline dataset
    (``offline.seed`` set) is cached in ``offline_dir`` (default: ``<run>/offline``). ``env`` replaces the
    in-process env (the node graph's ``GraphEnv``); ``on_update(agent)`` runs after pretraining and after
    every episode (the graph exports the critic to the controller there)."""
    progress = progress or (lambda msg: None)
    seed_dir = Path(seed_dir)
    ckpt_path = seed_dir / "checkpoint.pt"
    rng = np.random.default_rng(seed)
    torch.manual_seed(seed)
    env = make_env(run) if env is None else env
    env.reset(seed=seed)
    agent = build_agent(run, env, rng)
    on_update = on_update or (lambda agent: None)
    rows: list[dict] = []
    violations: list[dict] | None = [] if run.task in VIOLATION_TASKS else None
    wall_s = 0.0
    timing: dict[str, float] | None = dict.fromkeys(TIMING_KEYS, 0.0)
    started = time.perf_counter()
    if resume and ckpt_path.is_file():
        ckpt = _resume(ckpt_path, agent, rng, env, seed_dir)
        rows, wall_s = ckpt["rows"], ckpt["wall_s"]
        violations = _resumed_violations(ckpt, violations, seed_dir / VIOLATIONS)
        timing = ckpt.get("timing")  # None: a checkpoint of an earlier version, which did not time its parts
        offline_info = ckpt["offline"]
    else:
        offline_info = _start(run, env, agent, rng, seed, seed_dir, offline_dir, progress, timing)
    from tensorboardX import SummaryWriter  # imported here: workers that only evaluate do not need it

    writer = SummaryWriter(str(seed_dir / "tb"), purge_step=len(rows) + 1 if rows else None)
    if not rows:
        for key, value in offline_info.items():
            writer.add_scalar(f"offline/{key}", value, 0)
    on_update(agent)
    totals = {k: sum(r[k] for r in rows) for k in ("success", "violation", "reflexes")}
    progress({"seed": seed, "phase": "train", "episode": len(rows), **totals})

    def checkpoint() -> None:
        atomic.torch_save(
            ckpt_path,
            {
                "episode": len(rows),
                "rows": rows,
                "agent": agent.state_dict(),
                "rng": rng.bit_generator.state,
                "env_rng": env.np_random.bit_generator.state,
                "torch_rng": torch.get_rng_state(),
                "wall_s": wall_s + time.perf_counter() - started,
                "offline": offline_info,
                "timing": timing,
                "violations": violations,
            },
        )

    try:
        for episode in range(len(rows) + 1, run.episodes + 1):
            record = episode in (1, run.episodes)
            losses: dict[str, list[float]] = {}
            try:
                stats = run_episode(env, agent, run.reflex, run.agent.eps_safe, episode, record=record, losses=losses)
            except EpisodeNotStarted:  # nothing of this episode ran: the state is that after the last one
                if rows:
                    checkpoint()
                raise
            rows.append(stats.row())
            if timing is not None:
                timing["update_wall_s"] += stats.update_s
            on_update(agent)
            for k in totals:
                totals[k] += rows[-1][k]
            _log_episode(writer, stats, totals, losses)
            if record:
                _write_trajectory(seed_dir / "trajectories", episode, stats, env.action_fields)
            atomic.write_csv(seed_dir / "episodes.csv", rows, CSV_FIELDS)
            if violations is not None:  # (after episodes.csv, a run's own record; the checkpoint keeps both)
                _record_violation(violations, getattr(env, "unwrapped", env).layout, stats, seed_dir / VIOLATIONS)
            if episode % run.checkpoint_every == 0 or episode == run.episodes:
                checkpoint()
            progress({"seed": seed, "phase": "train", "episode": episode, **totals})
            if worker_sigint.requested() and episode < run.episodes:  # a Ctrl-C: stop here, nothing lost
                checkpoint()
                worker_sigint.stop(f"seed {seed} after episode {episode} (checkpoint written)")
    finally:
        _close_tb(writer, seed_dir / "tb", failing=sys.exc_info()[0] is not None)
    wall_s += time.perf_counter() - started
    return _summary(seed, rows, wall_s, timing)


def _resume(ckpt_path: Path, agent: Agent, rng, env, seed_dir: Path) -> dict[str, Any]:
    """The seed's checkpoint loaded into ``agent``, ``rng``, the env's and torch's generators, and its rows
    written to ``episodes.csv`` where the file differs from them; returns the checkpoint."""
    ckpt = load_checkpoint(ckpt_path)
    agent.load_state_dict(ckpt["agent"])
    rng.bit_generator.state = ckpt["rng"]
    env.np_random.bit_generator.state = ckpt["env_rng"]
    torch.set_rng_state(ckpt["torch_rng"])
    rows = ckpt["rows"]
    held, text = seed_dir / "episodes.csv", atomic.csv_text(rows, CSV_FIELDS)
    if rows and not (held.is_file() and _raw_text(held) == text):  # the checkpoint's rows: episodes after
        atomic.write_text(held, text)  # it train again, and a damaged file is mended (a whole one stays)
    return ckpt


def _start(run, env, agent: Agent, rng, seed: int, seed_dir: Path, offline_dir, progress, timing) -> dict[str, Any]:
    """A seed's start: its offline data collected (or the shared cache's), Q_risk and pi_rec pretrained on it,
    ``offline.json`` written; returns what ``offline.json`` holds (``timing``: its two phases added)."""
    progress({"seed": seed, "phase": "offline data"})
    t0 = time.perf_counter()
    offline = offline_dataset(run, env, Path(offline_dir or seed_dir.parent / "offline"), rng)
    agent.add_offline(offline.data)
    offline_info = {
        "tuples": len(offline),
        "violations": offline.violations,
        "attempted": offline.attempted,
        "minorized": offline.minorized,
    }
    progress({"seed": seed, "phase": "pretrain"})
    t1 = time.perf_counter()
    offline_info.update(agent.pretrain(run.agent.pretrain_steps))
    # how the pretrained Q_risk sees its own data: ranking, medians, what a reflex at eps_safe would stop
    offline_info.update({f"pretrained/{k}": v for k, v in agent.risk_report(offline.data).items()})
    timing["offline_wall_s"], timing["pretrain_wall_s"] = t1 - t0, time.perf_counter() - t1
    atomic.write_json(seed_dir / "offline.json", offline_info)
    return offline_info


def _write_trajectory(folder: Path, episode: int, stats: EpisodeStats, action_fields) -> None:
    """A recorded episode's ticks (``episode_<n>.csv``) and decisions (``episode_<n>_actions.csv``)."""
    atomic.write_text(folder / f"episode_{episode}.csv", _trajectory_csv(stats))
    atomic.write_text(folder / f"episode_{episode}_actions.csv", _actions_csv(stats, action_fields))


def _record_violation(violations: list[dict], layout, stats: EpisodeStats, path: Path) -> None:
    """The episode's violating decision (if any) appended to ``violations``, and the table written atomically
    where it changed: at a violation, and at episode 1 (a seed's file says that it recorded its violations,
    none too, and replaces one left by a run stopped before its first checkpoint; a resume writes the
    checkpoint's, ``_resumed_violations``)."""
    row = violation_row(layout, stats)
    if row is not None:
        violations.append(row)
    if row is not None or stats.episode == 1:
        atomic.write_csv(path, violations, VIOLATION_FIELDS)


def _resumed_violations(ckpt: dict[str, Any], violations: list[dict] | None, path: Path) -> list[dict] | None:
    """The violation rows a resumed seed goes on from: its checkpoint's, with ``path`` mended to them (rows of
    episodes after the checkpoint train again); None where the task records none or the checkpoint is of a
    version that did not (the file, incomplete, is not written)."""
    if violations is None or ckpt.get("violations") is None:
        return None
    violations = list(ckpt["violations"])
    text = atomic.csv_text(violations, VIOLATION_FIELDS)
    if not (path.is_file() and _raw_text(path) == text):
        atomic.write_text(path, text)
    return violations


def _close_tb(writer, tb_dir: Path, failing: bool) -> None:
    """Close the TensorBoard writer. Where the file system refuses its last events (the disk full), its
    event files stay as they are and tensorboardX's own flush at the process's end is disarmed (it would
    fail again, with a traceback); unless the seed is failing already, WriteFailed names ``tb_dir``."""
    try:
        writer.close()
    except OSError as exc:
        for events in (writer.all_writers or {}).values():
            events.event_writer._closed = True  # (its atexit cleanup closes an open one only)
            try:
                events.event_writer._worker.stop()  # its thread, which would fail on a closed queue
            except (OSError, AttributeError):
                pass
        if not failing:
            raise atomic.write_failed(tb_dir, exc) from None


def _raw_text(path: Path) -> str:
    """The file's text with its line ends as written (CSV's are CRLF; ``read_text`` would make them LF)."""
    with open(path, newline="") as f:
        return f.read()


def _log_episode(writer, stats: EpisodeStats, totals: dict[str, int], losses: dict[str, list[float]]) -> None:
    step = stats.episode
    for key, value in stats.row().items():
        if key not in ("episode", "error"):
            writer.add_scalar(f"episode/{key}", value, step)
    writer.add_scalar("cumulative/successes", totals["success"], step)
    writer.add_scalar("cumulative/violations", totals["violation"], step)
    for key, values in losses.items():
        writer.add_scalar(key, float(np.mean(values)), step)


def _trajectory_csv(stats: EpisodeStats) -> str:
    """One row per executed minor action; the maze's rows end in the contact force fx, fy, fz (N)."""
    force = bool(stats.trajectory) and len(stats.trajectory[0]) > 5
    lines = ["x,y,risk,recovery,decision" + (",fx,fy,fz" if force else "")]
    for x, y, r, rec, d, *f in stats.trajectory:
        lines.append(f"{x:.5f},{y:.5f},{r:.5f},{int(rec)},{d}" + "".join(f",{v:.4f}" for v in f))
    return "\n".join(lines) + "\n"


def _actions_csv(stats: EpisodeStats, fields: tuple[str, ...]) -> str:
    lines = [",".join(["decision", "x", "y", *fields, "recovery", "reflex"])]
    lines += [",".join(f"{v:.6g}" for v in row) for row in stats.actions]
    return "\n".join(lines) + "\n"
