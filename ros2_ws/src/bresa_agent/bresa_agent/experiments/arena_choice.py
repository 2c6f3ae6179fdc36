"""The default arena (the study ``nav_arena``, issue 35 step 2): each candidate's figures against the rule
fixed before the study ran (``ARENA_RULE``, docs/nav_results.md, "Step 2: the short run"), and the candidate
it chooses. ``bresa report results/nav_arena`` prints the section (``arena_section``)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bresa_agent.experiments.nav_records import SeedRecord, noise_total, seed_records
from bresa_agent.experiments.report_groups import Group, planned_seeds, setting_names
from bresa_agent.experiments.report_tables import markdown_table

ARENA_STUDY = "nav_arena"
"""The study whose report chooses the default arena (``config/studies/nav_arena.yaml``)."""
NOISE_MAJORITY = 0.5
"""A candidate's baseline violations must be noise-driven in more than this share (a strict majority)."""
ARENA_RULE = (
    "A candidate passes when both methods have every planned seed, every Bresa seed has a success, the "
    "baseline has at least one violation over its seeds, and more than half of the baseline's violations are "
    "noise-driven (every baseline seed's violations.csv read). Among the candidates that pass, the default is "
    "the one with the most noise-driven baseline violations, then the first in the study file. No candidate "
    "is chosen before every candidate has every seed; if none passes, none becomes the default."
)
"""The rule of step 2 (docs/nav_results.md, "Step 2: the short run"), fixed before the study ran."""


@dataclass(frozen=True)
class Candidate:
    """An arena candidate's figures in the arena study (a setting of it)."""

    setting: str
    planned: int | None
    bresa: list[SeedRecord]
    baseline: list[SeedRecord]

    def checks(self) -> list[tuple[str, str, bool]]:
        """(criterion, its figure, whether it passes), in ``ARENA_RULE``'s order."""
        planned = self.planned if self.planned is not None else max(len(self.bresa), len(self.baseline))
        successful = sum(r.first_success is not None for r in self.bresa)
        violations = sum(r.violations for r in self.baseline)
        noise = noise_total(self.baseline)
        missing = [r.seed for r in self.baseline if r.noise_driven is None or r.recorded != r.violations]
        return [
            (
                "every planned seed",
                f"Bresa {len(self.bresa)}/{planned}, baseline {len(self.baseline)}/{planned}",
                len(self.bresa) == planned and len(self.baseline) == planned and planned > 0,
            ),
            ("every Bresa seed has a success", f"{successful}/{len(self.bresa)} seeds", successful == len(self.bresa)),
            ("the baseline violates", f"{violations} violations", violations >= 1),
            (
                "most baseline violations noise-driven",
                f"{noise} of {violations}" if noise is not None else f"not recorded for seeds {missing}",
                noise is not None and noise > NOISE_MAJORITY * violations,
            ),
        ]

    @property
    def complete(self) -> bool:
        return self.checks()[0][2]

    @property
    def passes(self) -> bool:
        return all(ok for _, _, ok in self.checks())

    @property
    def noise(self) -> int:
        return noise_total(self.baseline) or 0


def arena_candidates(groups: list[Group], study: dict[str, Any]) -> list[Candidate]:
    """The arena study's candidates: every setting of its record (``study``), in the study file's order, those
    without a folder yet included (no seed: ``choose_arena`` waits for them); the settings with folders where
    the record names none."""
    by = {(g.setting, g.method): g for g in groups}
    named = [str(s["name"]) for s in study.get("settings") or [] if isinstance(s, dict) and "name" in s]
    return [
        Candidate(
            s,
            planned_seeds(study),
            seed_records(by[(s, "bresa")]) if (s, "bresa") in by else [],
            seed_records(by[(s, "baseline")]) if (s, "baseline") in by else [],
        )
        for s in named or setting_names(groups)
    ]


def choose_arena(candidates: list[Candidate]) -> tuple[Candidate | None, str]:
    """The default by ``ARENA_RULE``, and why (None: not yet, or none passes)."""
    if not candidates or not all(c.complete for c in candidates):
        waiting = [c.setting for c in candidates if not c.complete]
        return None, f"no choice yet: {', '.join(waiting) or 'no candidate'} without every planned seed"
    passing = [c for c in candidates if c.passes]
    if not passing:
        return None, "no candidate passes: none becomes the default"
    best = max(passing, key=lambda c: (c.noise, -candidates.index(c)))
    return best, f"the default: `{best.setting}` ({best.noise} noise-driven baseline violations)"


def arena_section(groups: list[Group], study: dict[str, Any]) -> list[str]:
    """The arena study's choice: each candidate's criteria, figures, pass or fail, and the default."""
    if study.get("study") != ARENA_STUDY:
        return []
    candidates = arena_candidates(groups, study)
    why = choose_arena(candidates)[1]
    md = ["## The default arena (issue 35, step 2)", "", ARENA_RULE, ""]
    rows = [
        [c.setting, criterion, figure, "pass" if ok else "fail"]
        for c in candidates
        for criterion, figure, ok in c.checks()
    ]
    md += markdown_table(["candidate", "criterion", "figure", "result"], rows)
    return md + [f"**Choice**: {why}.", ""]


def arena_choice(root: Path) -> tuple[str | None, str]:
    """The arena study ``root``'s default (its setting name, None: none) and why (``choose_arena``)."""
    from bresa_agent.experiments.report_groups import discover

    groups, study = discover(root)
    chosen, why = choose_arena(arena_candidates(groups, study))
    return (chosen.setting if chosen else None), why
