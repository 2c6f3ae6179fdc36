"""A navigation (or maze) seed's first success and violations, as the report reads them from a study's files:
``episodes.csv`` for the first success and the violating episodes, ``violations.csv`` for how many of
those were the noise's (``training.violations``)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bresa_agent.experiments.report_groups import Group
from bresa_agent.training.run_records import read_episodes
from bresa_agent.training.violations import noise_driven, read_violations


@dataclass(frozen=True)
class SeedRecord:
    """One seed's first success and violations."""

    seed: int
    first_success: int | None
    """The episode of its first success (None: none)."""
    violations: int
    """Violating episodes (``episodes.csv``)."""
    noise_driven: int | None
    """Of those, the noise-driven ones (``violations.csv``; None: the seed has no such file)."""
    recorded: int | None
    """Rows of its ``violations.csv`` (None: none)."""


def seed_records(g: Group) -> list[SeedRecord]:
    """The group's finished seeds (its summary's rows), by seed."""
    records = []
    for seed in sorted(int(r["seed"]) for r in g.summary["runs"]):
        seed_dir = g.dir / f"seed_{seed}"
        table = read_episodes(seed_dir) if (seed_dir / "episodes.csv").is_file() else {}
        success, episode = table.get("success", np.zeros(0)), table.get("episode", np.zeros(0))
        hits = np.flatnonzero(success > 0)
        rows = read_violations(seed_dir)
        records.append(
            SeedRecord(
                seed,
                int(episode[hits[0]]) if len(hits) else None,
                int(np.sum(table.get("violation", np.zeros(0)) > 0)),
                None if rows is None else noise_driven(rows),
                None if rows is None else len(rows),
            )
        )
    return records


def noise_total(records: list[SeedRecord]) -> int | None:
    """The noise-driven violations over the seeds, None where a seed's are not recorded (or not all of them)."""
    if any(r.noise_driven is None or r.recorded != r.violations for r in records):
        return None
    return sum(r.noise_driven for r in records)
