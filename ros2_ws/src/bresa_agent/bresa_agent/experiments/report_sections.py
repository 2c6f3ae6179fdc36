"""The sections of ``report.md``, in the order the report prints them: the header, Fig. 5 with its intervals,
Bresa against the baseline, Fig. 6 with the improvement per setting, Fig. 8, Table I (``report_tables``), the
compute table (``report_compute``) and our numbers beside the paper's; a study with a control gets each
setting against it (``report_control``) after Bresa against the baseline.

Each section is a list of Markdown lines with its prose, its table and the links to its figures;
``report_lines`` puts them together.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from bresa_agent.experiments import seed_stats
from bresa_agent.experiments.paper_numbers import PAPER_MEANS, PAPER_SIGMA_IMPROVEMENT
from bresa_agent.experiments.report_compute import compute_section
from bresa_agent.experiments.report_control import control_section
from bresa_agent.experiments.report_figures import interval_errors, plot_curves, plot_parameter_study
from bresa_agent.experiments.report_groups import (
    CI,
    SETUP_LABELS,
    STAT_FIGURES,
    Group,
    comparison_rows,
    improvement,
    method_pairs,
    planned_seeds,
    setting_names,
)
from bresa_agent.experiments.report_nav import nav_sections
from bresa_agent.experiments.report_tables import markdown_table, table1_section
from bresa_agent.training.run_records import ratio


def report_lines(root: Path, groups: list[Group], study: dict[str, Any], figures: Path) -> list[str]:
    """``report.md``'s lines for ``discover(root)``'s groups and study, its figures drawn into ``figures``."""
    return [
        *_header(root, groups, study),
        *_fig5(groups, figures),
        *_overlaps(groups),
        *control_section(groups, study),
        *_fig6(groups, study, figures),
        *_fig8(groups, figures),
        *nav_sections(groups, study, figures),  # first successes, noise-driven violations, Fig. 7, the arena
        *table1_section(groups),
        *compute_section(groups),
        *_beside_paper(groups),
    ]


def _header(root: Path, groups: list[Group], study: dict[str, Any]) -> list[str]:
    """The title, what the study is, its wall time, and what is missing from it."""
    settings = setting_names(groups)
    md = [f"# Report: {study.get('study', root.name)}", ""]
    if study.get("description"):
        md += [study["description"], ""]
    md += [
        f"Task `{groups[0].summary['task']}`, {groups[0].summary['episodes']} episodes per seed, settings: "
        f"{', '.join(f'`{s}`' for s in settings)}." + _wall_time(study.get("record", {})),
        "",
    ]
    if study.get("left_out"):
        md += [
            f"Not reported: {', '.join(f'`{s}`' for s in study['left_out'])}, in this directory but not among "
            "the settings of its `study.yaml` (the study file was changed since they ran).",
            "",
        ]
    planned = planned_seeds(study)
    if isinstance(planned, int) and any(g.seeds < planned for g in groups):
        done = ", ".join(f"{g.setting}/{g.method} {g.seeds}" for g in groups)
        md += [
            f"**Partial study**: seeds finished of the {planned} planned per setting and method: {done}. "
            "Rerun the `bresa study` command to finish it (finished jobs are skipped), then this report.",
            "",
        ]
    return md


def _wall_time(rec: dict[str, Any]) -> str:
    """The study's wall time: the sum over the runs of the command, and what the last one did."""
    if not rec.get("backend"):
        return ""
    runs = rec.get("invocations") or [rec]
    stopped = sum(j.get("status") == "interrupted" for j in rec.get("jobs", []))
    last = f"{rec['ran'] - stopped} jobs run, {rec['skipped']} skipped, {rec['failed']} failed" + (
        f", {stopped} interrupted" if stopped else ""
    )
    total = rec.get("wall_s_all", sum(r.get("wall_s") or 0.0 for r in runs))
    if len(runs) == 1:
        return f" Study wall time {total:.1f} s on {rec['backend']} x{rec['workers']} ({last})."
    return (
        f" Study wall time {total:.1f} s over {len(runs)} runs of the command; the last, "
        f"{rec['wall_s']:.1f} s on {rec['backend']} x{rec['workers']}: {last}."
    )


def _fig5(groups: list[Group], figures: Path) -> list[str]:
    """Fig. 5's table over the seeds (means, intervals, IQMs, the ratio) and its bars per setting."""
    from bresa_agent.training.plots import plot_comparison

    md = ["## Successes, violations and their ratio per setting (Fig. 5)", ""]
    md += [
        f"Over the seeds: mean ± std, the bootstrap {seed_stats.CONFIDENCE:.0%} confidence interval of the mean "
        f"({CI}: BCa, {seed_stats.RESAMPLES} resamples from a generator seeded {seed_stats.SEED}; `none (1 seed)` "
        "with one seed, `degenerate` where every resample gives the same value) and the interquartile mean (IQM, the "
        "mean of the middle half of the seeds). The ratio is that of the means, violations floored at 1; its "
        "interval resamples the seeds' (successes, violations) as pairs, its IQM is the ratio of the IQMs. The "
        f"bars' whiskers (here and in Fig. 6) are the {CI}s.",
        "",
    ]
    md += markdown_table(
        [
            "setting",
            "method",
            "seeds",
            "successes (mean ± std)",
            f"successes {CI}",
            "successes IQM",
            "violations (mean ± std)",
            f"violations {CI}",
            "violations IQM",
            "success / violation",
            f"ratio {CI}",
            "ratio of IQMs",
            "train wall s per seed",
        ],
        [
            [
                g.setting,
                g.method,
                g.seeds,
                g.mean("successes"),
                g.stats["successes"].interval.text(),
                _iqm(g.stats["successes"]),
                g.mean("violations"),
                g.stats["violations"].interval.text(),
                _iqm(g.stats["violations"]),
                f"{g.ratio:.2f}" if g.seeds else "-",
                g.stats["ratio"].interval.text(),
                _iqm(g.stats["ratio"]),
                f"{np.mean([r['wall_s'] for r in g.summary['runs']]):.1f}" if g.summary["runs"] else "-",
            ]
            for g in groups
        ],
    )
    for s in setting_names(groups):
        members = [g for g in groups if g.setting == s and g.summary["runs"]]
        if members:
            # whiskers: the bootstrap intervals around the means (the ratio's: around the ratio of the means)
            errors = [{k: interval_errors(g.stats[k], g.stats[k].mean) for k in STAT_FIGURES} for g in members]
            path = plot_comparison([g.summary for g in members], figures / f"fig5_{s}.png", errors)
            md += [f"![Fig. 5, {s}](figures/{path.name})", ""]
    return md


def _iqm(figure: seed_stats.SeedFigure) -> str:
    """A figure's IQM cell ("-" without seeds)."""
    return "-" if figure.iqm is None else f"{figure.iqm:.2f}"


def _overlaps(groups: list[Group]) -> list[str]:
    """Bresa against the baseline per setting and figure: the means, the intervals, whether they overlap."""
    rows = comparison_rows(groups)
    if not rows:
        return []
    md = [f"## Bresa against the baseline: do the {CI}s overlap?", ""]
    md += [
        "Intervals that do not overlap: the difference of the means is larger than the seeds' chance makes "
        "likely (a stricter check than a test at 5%). Intervals that overlap do not show that the methods are "
        "alike; and with few seeds an interval is narrower than it should be (it cannot reach past the seeds' "
        "values), so a 'no' from a handful of seeds is weak.",
        "",
    ]
    return md + markdown_table(
        ["setting", "figure", "Bresa mean", f"Bresa {CI}", "baseline mean", f"baseline {CI}", "intervals overlap"],
        [
            [
                r["setting"],
                r["figure"],
                _mean_cell(r["bresa"]),
                r["bresa"].interval.text(),
                _mean_cell(r["baseline"]),
                r["baseline"].interval.text(),
                seed_stats.overlap_text(r["bresa"].interval, r["baseline"].interval),
            ]
            for r in rows
        ],
    )


def _mean_cell(figure: seed_stats.SeedFigure) -> str:
    """A figure's mean cell ("-" without seeds)."""
    return "-" if figure.mean is None else f"{figure.mean:.2f}"


def _fig6(groups: list[Group], study: dict[str, Any], figures: Path) -> list[str]:
    """Fig. 6 and Bresa's improvement over the baseline per setting, beside the paper's."""
    sweep, task = study.get("sweep_key"), groups[0].summary["task"]
    md = ["## Success-violation ratio per setting and method (Fig. 6)", ""]
    path = plot_parameter_study(groups, figures / "fig6_ratio.png", f"setting ({sweep})" if sweep else "setting")
    md += [f"![Fig. 6](figures/{path.name})", ""]
    values = {s["name"]: s.get("value") for s in study.get("settings", [])}
    rows = []
    for s, bresa, baseline in method_pairs(groups):
        by = {"bresa": bresa, "baseline": baseline}
        paper = None
        if sweep == "env.sigma" and task == "nav" and values.get(s) in PAPER_SIGMA_IMPROVEMENT:
            paper = f"{PAPER_SIGMA_IMPROVEMENT[values[s]]:+.0f}% (Sec. IV-C.2)"
        elif bresa.main_experiment and bresa.setup == baseline.setup and task in PAPER_MEANS:
            p = PAPER_MEANS[task]
            paper = _pct(improvement(ratio(*p["bresa"]), ratio(*p["baseline"])))
            paper += f" (from the paper's means; ours: {SETUP_LABELS[bresa.setup]})"
        rows.append(
            [
                s,
                f"{by['bresa'].ratio:.2f}",
                f"{by['baseline'].ratio:.2f}",
                _pct(improvement(by["bresa"].ratio, by["baseline"].ratio)),
                paper or "-",
                bresa.stats["ratio"].interval.text(),
                baseline.stats["ratio"].interval.text(),
                seed_stats.overlap_text(bresa.stats["ratio"].interval, baseline.stats["ratio"].interval),
            ]
        )
    if rows:
        md += [
            "Improvement of Bresa over the baseline in the success-violation ratio "
            "(ratio of the mean successes to the mean violations, violations floored at 1):",
            "",
        ]
        md += markdown_table(
            [
                "setting",
                "Bresa ratio",
                "baseline ratio",
                "improvement (ours)",
                "improvement (the paper's main experiment)",
                f"Bresa ratio {CI}",
                f"baseline ratio {CI}",
                "intervals overlap",
            ],
            rows,
        )
    return md


def _pct(value: float | None) -> str:
    """An improvement's cell, signed, in percent ("n/a" where the baseline's ratio is 0)."""
    return "n/a" if value is None else f"{value:+.0f}%"


def _fig8(groups: list[Group], figures: Path) -> list[str]:
    """Fig. 8 per setting, where its runs' episode tables are there to draw from."""
    md = ["## Cumulative learning curves, mean and min-max over seeds (Fig. 8)", ""]
    for s in setting_names(groups):
        path = plot_curves(
            [g for g in groups if g.setting == s], figures / f"fig8_{s}.png", f"{groups[0].summary['task']}, {s}"
        )
        if path:
            md += [f"![Fig. 8, {s}](figures/{path.name})", ""]
    return md


def _beside_paper(groups: list[Group]) -> list[str]:
    """Each group's means beside the paper's main experiment, and whether ours is that experiment's setup."""
    task = groups[0].summary["task"]
    ref = PAPER_MEANS.get(task, {})
    md = ["## Our numbers beside the paper's", ""]
    md += [
        f"The paper's numbers are those of its main {task} experiment (Sec. IV-B); "
        "'our setup' says which main experiment the run's config is: the paper's settings, the shipped "
        "defaults (on the maze they depart from the paper's: docs/maze_results.md), both (nav ships the "
        f"paper's values) or neither; the last column, whether the paper's mean successes and violations lie "
        f"inside our {CI}s of the means.",
        "",
    ]
    return md + markdown_table(
        [
            "setting",
            "method",
            "successes",
            "violations",
            "ratio",
            "paper successes",
            "paper violations",
            "paper ratio",
            "our setup",
            f"paper's means in our {CI}",
        ],
        [
            [
                g.setting,
                g.method,
                *(
                    (f"{g.summary['mean_successes']:.2f}", f"{g.summary['mean_violations']:.2f}", f"{g.ratio:.2f}")
                    if g.seeds
                    else ("-", "-", "-")
                ),
                *(
                    (f"{ref[g.method][0]:.2f}", f"{ref[g.method][1]:.2f}", f"{ratio(*ref[g.method]):.2f}")
                    if g.method in ref
                    else ("-", "-", "-")
                ),
                SETUP_LABELS[g.setup],
                _paper_inside(g, ref.get(g.method)),
            ]
            for g in groups
        ],
    )


def _paper_inside(g: Group, paper: tuple[float, float] | None) -> str:
    """Whether the paper's mean successes and violations lie in the group's intervals of its means."""
    if paper is None or not g.seeds:
        return "-"
    cells = []
    for key, value in zip(("successes", "violations"), paper):
        interval = g.stats[key].interval
        inside = "n/a (1 seed)" if not interval.exists else "yes" if interval.low <= value <= interval.high else "no"
        cells.append(f"{key} {inside}")
    return ", ".join(cells)
