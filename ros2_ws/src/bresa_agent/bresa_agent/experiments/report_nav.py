"""The report's sections on how each seed learned and why it violated (issue 35), and the arena study's choice.

- **First success in every seed**: per (setting, method), the episode of each seed's first success
  (``episodes.csv``) and how many seeds had one.
- **Noise-driven violations** (navigation): per (setting, method) and per seed, how many of the violations
  were the noise's, from ``violations.csv`` (``training.violations``: the violating decision's intended
  straight path was safe), with a map of the violating decisions over the arena.
- **Fig. 7**: the first and the last recorded episode over the arena, coloured by Q_risk, of the seed whose
  trajectories the results hold (``trajectory_files``: one seed per setting and method, to keep
  ``results/`` small).
- **The best setting** of a parameter study (Fig. 6): per method, the setting with the best success-violation
  ratio, whether its interval overlaps the next best's, and the paper's best for the method
  (``PAPER_BEST_SETTINGS``, with Sec. IV-D's one value for both methods: ``PAPER_BEST_BOTH``).
- **The default arena** (the study ``nav_arena``, issue 35 step 2): each candidate's figures against the
  rule fixed before the study ran (``ARENA_RULE``, docs/nav_results.md), and the candidate it chooses.

Everything is read from the study's files (a study directory or its ``results/<study>`` folder).

The arena probe's table in docs/nav_results.md (issue 35, step 1) is generated here too, from the committed
``bresa sim probe-arena --json`` outputs (``probe_table``)::

    python -m bresa_agent.experiments.report_nav results/nav_arena_probe docs/nav_results.md [--check]
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from bresa_agent import atomic
from bresa_agent.experiments import seed_stats
from bresa_agent.experiments.paper_numbers import PAPER_BEST_BOTH, PAPER_BEST_SETTINGS
from bresa_agent.experiments.report_groups import CI, Group, planned_seeds, setting_names
from bresa_agent.experiments.report_tables import markdown_table
from bresa_agent.training.run_records import read_episodes, recorded_episodes, seed_dirs
from bresa_agent.training.violations import TASKS as VIOLATION_TASKS
from bresa_agent.training.violations import noise_driven, read_violations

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


def _first_cell(records: list[SeedRecord]) -> str:
    return ", ".join(f"{r.seed}: {r.first_success if r.first_success is not None else 'never'}" for r in records)


def _noise_cell(r: SeedRecord) -> str:
    if r.noise_driven is None:
        return f"{r.seed}: not recorded ({r.violations} violations)"
    return f"{r.seed}: {r.noise_driven} of {r.violations}"


def noise_total(records: list[SeedRecord]) -> int | None:
    """The noise-driven violations over the seeds, None where a seed's are not recorded (or not all of them)."""
    if any(r.noise_driven is None or r.recorded != r.violations for r in records):
        return None
    return sum(r.noise_driven for r in records)


def first_success_section(groups: list[Group]) -> list[str]:
    """The episode of each seed's first success, and the seeds with one."""
    md = ["## First success in every seed", ""]
    md += [
        "Per seed (`seed: episode`), the episode of its first success in training (`episodes.csv`); `never`: "
        "no success in its episodes.",
        "",
    ]
    rows = []
    for g in groups:
        records = seed_records(g)
        done = sum(r.first_success is not None for r in records)
        rows.append([g.setting, g.method, f"{done}/{len(records)}", _first_cell(records) or "-"])
    return md + markdown_table(["setting", "method", "seeds with a success", "first success per seed"], rows)


def noise_section(groups: list[Group], figures: Path) -> list[str]:
    """How many violations were the noise's, per (setting, method) and per seed, and their map."""
    if groups[0].summary["task"] not in VIOLATION_TASKS:
        return []
    md = ["## Violations: noise-driven or aimed", ""]
    md += [
        "A violation is *noise-driven* when the intended action of the decision that violated had a safe "
        "straight path from its start (it stays in the arena and touches no obstacle): the noise of its minor "
        "steps (Eq. 3) carried it in, which a check at the decision (the baseline's Eq. 1) cannot see and a "
        "check at every minor action (Bresa's reflex) can. Otherwise the action was aimed into the obstacle. "
        "From each seed's `violations.csv`; `not recorded`: a seed trained before the file existed.",
        "",
    ]
    rows = []
    for g in groups:
        records = seed_records(g)
        total, noise = sum(r.violations for r in records), noise_total(records)
        cell = f"{noise} of {total}" if noise is not None else "not recorded for every seed"
        rows.append([g.setting, g.method, total, cell, "; ".join(_noise_cell(r) for r in records) or "-"])
    md += markdown_table(["setting", "method", "violations", "noise-driven", "per seed (noise-driven of all)"], rows)
    for s in setting_names(groups):
        path = plot_violations([g for g in groups if g.setting == s], figures / f"violations_{s}.png", s)
        if path:
            md += [f"![Violations, {s}](figures/{path.name})", ""]
    return md


def group_layout(g: Group):
    """The group's arena: its ``layout.json`` (the layout's contents when it ran), else its config's file;
    None where it has neither."""
    from bresa_sim.nav import Layout

    held = g.dir / "layout.json"
    if held.is_file():
        data = json.loads(held.read_text())["layout"]
        return Layout(
            arena=tuple(data["arena"]),
            start=tuple(data["start"]),
            goal=tuple(data["goal"]),
            goal_radius=float(data["goal_radius"]),
            obstacles=np.asarray(data["obstacles"], dtype=np.float64),
        )
    if not (g.dir / "config.yaml").is_file():
        return None
    import yaml

    return Layout.load(yaml.safe_load((g.dir / "config.yaml").read_text())["env"]["layout"])


def plot_violations(groups: list[Group], out: Path, title: str) -> Path | None:
    """Each method's violating decisions over the arena (a panel per method): the intended straight path
    from the decision's start, green where it was safe (noise-driven), red where it was aimed, and a cross
    where the violating minor action ended."""
    rows = {g.method: [r for d in seed_dirs(g.dir) for r in (read_violations(d) or [])] for g in groups}
    layouts = [group_layout(g) for g in groups]
    if not any(rows.values()) or any(layout is None for layout in layouts):
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from bresa_agent.training.plots import _draw_layout

    fig, axes = plt.subplots(1, len(groups), figsize=(6 * len(groups), 4.4), squeeze=False)
    for ax, g, layout in zip(axes[0], groups, layouts):
        _draw_layout(ax, layout)
        for r in rows[g.method]:
            color = "tab:green" if r["path_safe"] else "tab:red"
            ax.plot([r["x"], r["x"] + r["dx"]], [r["y"], r["y"] + r["dy"]], color=color, lw=1.0)
            ax.plot(r["end_x"], r["end_y"], marker="x", color=color, ms=5)
        noise = sum(r["path_safe"] > 0 for r in rows[g.method])
        ax.set_title(f"{g.method}: {noise} of {len(rows[g.method])} noise-driven (green)")
    fig.suptitle(f"violating decisions, {title}")
    fig.tight_layout()
    atomic.save_figure(out, fig, dpi=120)
    plt.close(fig)
    return out


def trajectory_seed(g: Group) -> Path | None:
    """The group's first finished seed with recorded trajectories (None: none)."""
    return next((d for d in seed_dirs(g.dir) if recorded_episodes(d)), None)


def fig7_section(groups: list[Group], figures: Path) -> list[str]:
    """Fig. 7 per (setting, method) whose results hold a seed's recorded trajectories."""
    if groups[0].summary["task"] != "nav":
        return []
    from bresa_agent.training.plots import plot_trajectories

    md = []
    for g in groups:
        seed_dir, layout = trajectory_seed(g), group_layout(g)
        if seed_dir is None or layout is None:
            continue
        out = figures / f"fig7_{g.setting}_{g.method}.png"
        if plot_trajectories(g.dir, layout, f"{g.method}, {g.setting}", out=out, seed_dir=seed_dir):
            md += [f"![Fig. 7, {g.setting} / {g.method}](figures/{out.name})", ""]
    if not md:
        return []
    head = [
        "## Trajectories over the arena (Fig. 7)",
        "",
        "The first and the last training episode of one seed per setting and method (the first seed whose "
        "trajectories the results hold), every executed minor action coloured by Q_risk; recovery decisions "
        "outlined in red.",
        "",
    ]
    return head + md


def paper_best_cell(sweep: str, method: str, ours: Any) -> str:
    """The paper's best ``sweep`` for ``method`` and its section (``PAPER_BEST_SETTINGS``), then the one value
    for both methods that Sec. IV-D names, where it names one (``PAPER_BEST_BOTH``); "ours too" beside each
    that is ``ours`` (our best setting's value)."""

    def named(value: float, where: str, both: bool = False) -> str:
        notes = [where, *(["both methods"] if both else []), *(["ours too"] if ours == value else [])]
        return f"{value:g} ({'; '.join(notes)})"

    cells = []
    if method in PAPER_BEST_SETTINGS.get(sweep, {}):
        cells.append(named(*PAPER_BEST_SETTINGS[sweep][method]))
    if sweep in PAPER_BEST_BOTH:
        cells.append(named(*PAPER_BEST_BOTH[sweep], both=True))
    return ", ".join(cells) or "none named"


def optimum_section(groups: list[Group], study: dict[str, Any]) -> list[str]:
    """A parameter study's best setting per method (by the ratio), against the next best and the paper's."""
    sweep = study.get("sweep_key")
    if not sweep:
        return []
    values = {s["name"]: s.get("value") for s in study.get("settings", []) if isinstance(s, dict)}
    rows = []
    for method in dict.fromkeys(g.method for g in groups):
        ranked = sorted((g for g in groups if g.method == method and g.seeds), key=lambda g: -g.ratio)  # (stable)
        if not ranked:
            continue
        best, runner = ranked[0], (ranked[1] if len(ranked) > 1 else None)
        interval = best.stats["ratio"].interval
        rows.append(
            [
                method,
                f"{values.get(best.setting, best.setting)}",
                f"{best.ratio:.2f} {interval.text()}",
                f"{values.get(runner.setting, runner.setting)}: {runner.ratio:.2f} {runner.stats['ratio'].interval.text()}"
                if runner
                else "-",
                seed_stats.overlap_text(interval, runner.stats["ratio"].interval) if runner else "-",
                paper_best_cell(sweep, method, values.get(best.setting)),
            ]
        )
    md = [f"## The best setting of `{sweep}` per method (Fig. 6)", ""]
    md += [
        f"By the success-violation ratio (of the mean successes to the mean violations); its {CI} beside the next "
        "best's, and whether they overlap (where they do, these seeds do not tell the two apart). The paper's "
        "best is the value it names for the method, with its section (Sec. IV-B.1b names the discounts per "
        "method), and beside it the one value for both methods that Sec. IV-D's discussion of Fig. 6 names "
        "where it names one.",
        "",
    ]
    head = ["method", f"our best {sweep}", f"its ratio, {CI}", f"next best: ratio, {CI}", "intervals overlap"]
    return md + markdown_table([*head, "the paper's best"], rows)


def trajectory_files(src: Path, task: str, seeds: list[int]) -> list[Path]:
    """The recorded trajectories a (setting, method) exports, relative to ``src``: navigation only (the
    maze's are 1 kHz ticks, megabytes an episode), of the lowest of ``seeds`` (its finished ones, those the
    results hold included) and only where ``src`` has that seed's (``trajectories/episode_<n>*.csv``: the
    first and the last episode, a few hundred kB)."""
    if task != "nav" or not seeds:
        return []
    folder = Path(src) / f"seed_{min(seeds)}" / "trajectories"
    return sorted(p.relative_to(src) for p in folder.glob("episode_*.csv")) if folder.is_dir() else []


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


def nav_sections(groups: list[Group], study: dict[str, Any], figures: Path) -> list[str]:
    """The sections of this module, in the report's order."""
    return [
        *optimum_section(groups, study),
        *first_success_section(groups),
        *noise_section(groups, figures),
        *fig7_section(groups, figures),
        *arena_section(groups, study),
    ]


PROBE_BEGIN = "<!-- BEGIN probe table: python -m bresa_agent.experiments.report_nav results/nav_arena_probe docs/nav_results.md -->"
PROBE_END = "<!-- END probe table -->"
PROBE_SIGMAS = (0.02, 0.08)
"""The probe table's columns: the paper's sigma (Sec. IV-B.1) and Fig. 6b's largest."""


def _probe_cell(probe: dict[str, Any]) -> str:
    """A probe's violating share: ``k of n: share% [low%, high%]`` (Wilson's 95% interval)."""
    low, high = probe["share_ci95"]
    return (
        f"{probe['violations']} of {probe['samples']}: {100 * probe['share']:.2f} [{100 * low:.2f}, {100 * high:.2f}]"
    )


def probe_table(folder: Path) -> str:
    """The probe table (a row per layout, by file name; a column per ``PROBE_SIGMAS``) of the probe outputs
    in ``folder`` (``<layout>_sigma<S>.json``: ``bresa sim probe-arena --layout L --sigma S --json``);
    ValueError where a layout lacks one of the sigmas or a file is not a probe's."""
    by: dict[str, dict[float, dict[str, Any]]] = {}
    for path in sorted(Path(folder).glob("*.json")):
        try:
            probe = json.loads(path.read_text())
            by.setdefault(str(probe["layout"]), {})[float(probe["sigma"])] = probe
        except (ValueError, KeyError, TypeError):
            raise ValueError(f"{path} is not a `bresa sim probe-arena --json` output") from None
    rows = []
    for layout, probes in sorted(by.items()):
        if set(probes) != set(PROBE_SIGMAS):
            raise ValueError(f"{folder}: {layout} needs one probe at each sigma {PROBE_SIGMAS}, has {sorted(probes)}")
        low, high = (probes[s] for s in PROBE_SIGMAS)
        grazing = {low["grazing"], high["grazing"]}  # (the same draws at both sigmas: one count)
        rows.append(
            [
                f"`{layout}`",
                _probe_cell(low),
                _probe_cell(high),
                f"{' / '.join(map(str, sorted(grazing)))} ({low['grazing_violations']} / {high['grazing_violations']})",
            ]
        )
    seeds = sorted({p["seed"] for probes in by.values() for p in probes.values()})
    samples = sorted({g["samples"] for probes in by.values() for p in probes.values() for g in p["gaps"]})
    head = [
        "arena",
        f"sigma {PROBE_SIGMAS[0]:g} (Sec. IV-B.1)",
        f"sigma {PROBE_SIGMAS[1]:g} (Fig. 6b's largest)",
        f"grazing (violating at {PROBE_SIGMAS[0]:g} / {PROBE_SIGMAS[1]:g})",
    ]
    note = f"Seed {', '.join(map(str, seeds))}, {', '.join(map(str, samples))} kept actions per gap, from `results/{Path(folder).name}`."
    return "\n".join([note, "", *markdown_table(head, rows)])


def update_probe_table(doc: Path, folder: Path, check: bool = False) -> bool:
    """Rewrite ``doc``'s probe table from ``folder`` (unless ``check``); whether it differed."""
    from bresa_agent.experiments.readme_block import readme_with_block

    text = Path(doc).read_text()
    new = readme_with_block(text, probe_table(folder), Path(doc), PROBE_BEGIN, PROBE_END)
    if new != text and not check:
        atomic.write_text(Path(doc), new)
    return new != text


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m bresa_agent.experiments.report_nav", description="rewrite the arena probe's table of a doc"
    )
    p.add_argument("folder", type=Path, help="the probe outputs (results/nav_arena_probe)")
    p.add_argument("doc", type=Path, help="the doc with the table's markers (docs/nav_results.md)")
    p.add_argument("--check", action="store_true", help="exit 1 where the doc's table differs; write nothing")
    args = p.parse_args(argv)
    try:
        differs = update_probe_table(args.doc, args.folder, args.check)
    except (OSError, ValueError) as exc:
        print(f"report_nav: error: {exc}", file=sys.stderr)
        return 2
    verb = ("differs" if args.check else "rewritten") if differs else "up to date"
    print(f"{args.doc}: the probe table {verb} (from {args.folder})")
    return 1 if differs and args.check else 0


if __name__ == "__main__":
    sys.exit(main())
