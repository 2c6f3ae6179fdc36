"""Reading a run directory back: per-seed episode tables and the summary."""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import numpy as np

TIMING_KEYS = ("offline_wall_s", "pretrain_wall_s", "update_wall_s")
"""Where a seed's training time went (summary.json's runs): collecting or loading the offline data,
pretraining Q_risk and pi_rec, and the online updates; the rest of ``wall_s`` is the env, the critic's
checks, logging and checkpoints."""


def read_record(path: Path, parse) -> Any:
    """A study's or run's file parsed by ``parse`` (``json.loads``, ``yaml.safe_load``), or ConfigError naming
    it: a damaged file is bad input (exit 2), not a traceback."""
    import yaml

    from bresa_agent.config import ConfigError

    try:
        return parse(Path(path).read_text())
    except (OSError, UnicodeDecodeError, ValueError, yaml.YAMLError) as exc:
        why = f"{type(exc).__name__}: {exc}".splitlines()[0]
        raise ConfigError(f"{path} cannot be read ({why}); move it away (or choose another --out)") from None


def ratio(successes: float, violations: float) -> float:
    """The success-violation ratio, with violations floored at 1 (so that zero violations stays finite)."""
    return successes / max(violations, 1.0)


TEXT_COLUMNS = ("error",)


def read_episodes(seed_dir: Path) -> dict[str, np.ndarray]:
    """Columns of ``seed_<k>/episodes.csv`` as arrays (numbers; ``error`` as strings)."""
    with open(seed_dir / "episodes.csv") as f:
        rows = list(csv.DictReader(f))
    return {
        key: np.array([r[key] if key in TEXT_COLUMNS else float(r[key]) for r in rows])
        for key in (rows[0] if rows else [])
    }


def seed_dirs(run_dir: Path) -> list[Path]:
    """The seeds of a run that have an episode table; where the run has a ``summary.json``, only the seeds it
    lists as finished (a study's summary grows seed by seed, and a seed still training would cut every
    curve to its length and count in the spread)."""
    dirs = [d for d in Path(run_dir).glob("seed_*") if (d / "episodes.csv").is_file()]
    summary = Path(run_dir) / "summary.json"
    if summary.is_file():
        finished = {int(r["seed"]) for r in json.loads(summary.read_text()).get("runs", [])}
        dirs = [d for d in dirs if int(d.name.split("_")[1]) in finished]
    return sorted(dirs, key=lambda d: int(d.name.split("_")[1]))


def cumulative(run_dir: Path, column: str) -> np.ndarray:
    """(seeds, episodes) cumulative sums of a column over the finished seeds (``seed_dirs``) whose table has
    rows (an emptied or header-only file is left out), truncated to the shortest."""
    tables = [read_episodes(d) for d in seed_dirs(run_dir)]
    series = [np.cumsum(t[column]) for t in tables if len(t.get(column, ()))]
    if not series:
        raise FileNotFoundError(f"no seed_*/episodes.csv with episodes in {run_dir}")
    n = min(len(s) for s in series)
    return np.stack([s[:n] for s in series])


def read_summary(run_dir: Path) -> dict:
    path = Path(run_dir) / "summary.json"
    if not path.is_file():
        raise FileNotFoundError(f"{path} does not exist (is {run_dir} a finished `bresa train` run?)")
    from bresa_agent.config import ConfigError

    try:
        summary = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ConfigError(f"{path}: not valid JSON ({exc})") from None
    missing = [k for k in ("task", "method", "episodes", "runs") if not isinstance(summary, dict) or k not in summary]
    missing += [
        f"runs[{i}].{k}"
        for i, r in enumerate(summary.get("runs", []) if not missing else [])
        for k in ("seed", "successes", "violations")
        if not isinstance(r, dict) or k not in r
    ]
    if missing:
        raise ConfigError(f"{path}: not a `bresa train` summary (no {', '.join(missing[:3])})")
    return summary


def best_seed(run_dir: Path) -> int:
    """The seed with the best success-violation ratio in the run's summary; ties (the ratio floors violations
    at 1, so 0 and 1 tie): fewer violations, then more successes, then the lower seed (whatever the order of
    the summary's rows)."""
    from bresa_agent.config import ConfigError

    runs = read_summary(run_dir)["runs"]
    if not runs:
        raise ConfigError(f"{run_dir}/summary.json lists no finished seed")
    return best_of(runs)


def best_of(runs) -> int:
    """``best_seed`` of summary rows (a non-empty iterable of them)."""
    return max(
        runs, key=lambda r: (ratio(r["successes"], r["violations"]), -r["violations"], r["successes"], -r["seed"])
    )["seed"]


def trained_episodes(run_dir: Path, seed: int) -> int | None:
    """How many episodes the run's seed has trained (its summary row): a test resumes only on the same
    checkpoint (a seed trained on since gives other episodes)."""
    try:
        return next((int(r.get("episodes", 0)) for r in read_summary(run_dir)["runs"] if r["seed"] == seed), None)
    except (FileNotFoundError, ValueError):  # (ConfigError is a ValueError)
        return None


def read_trajectory(path: Path) -> np.ndarray:
    """(N, 5) rows x, y, risk, recovery, decision (a maze episode's force columns after them are left out)."""
    lines = Path(path).read_text().splitlines()[1:]
    if not lines:
        return np.zeros((0, 5))
    return np.loadtxt(lines, delimiter=",", ndmin=2, usecols=range(5)).reshape(-1, 5)


def recorded_episodes(seed_dir: Path) -> list[Path]:
    """The per-tick trajectory CSVs of a seed (``trajectories/episode_<n>.csv``), by episode."""
    files = [
        p
        for p in (Path(seed_dir) / "trajectories").glob("episode_*.csv")
        if p.stem.split("_")[1:2] and p.stem.count("_") == 1
    ]
    return sorted(files, key=lambda p: int(p.stem.split("_")[1]))


def read_actions(path: Path) -> dict[str, np.ndarray]:
    """Columns of a ``trajectories/episode_<n>_actions.csv`` (one row per decision)."""
    with open(path) as f:
        rows = list(csv.DictReader(f))
    return {key: np.array([float(r[key]) for r in rows]) for key in (rows[0] if rows else [])}
