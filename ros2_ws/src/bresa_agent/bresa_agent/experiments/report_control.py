"""A study's settings read against its control (``control:`` in the study file), and the generated figures of
``docs/maze_results.md``'s hypothesis tests.

Per setting and method: the successes and violations over the seeds (mean, bootstrap 95% interval:
``seed_stats``), the difference of the means from the control's and whether the two intervals overlap. Per
setting: how the pretrained Q_risk separates the offline tuples (each seed's ``offline.json``: ROC AUC, the
median risk of the safe tuples and of the violations, the share of safe tuples above eps_safe) and the first
episode's reflexes (``episodes.csv``), so that a pretraining-only probe (``--set episodes=1``) reports too.

``hypotheses_block`` is the block of ``docs/maze_results.md`` between its marker lines, made from
``results/maze_hypotheses`` and ``results/maze_hypotheses_probe`` alone; ``bresa report --hypotheses``
rewrites it and ``test_report_control.py::test_the_docs_hypothesis_figures_are_the_ones_generated_from_results``
fails when the doc's block differs. Verdicts are the doc's prose.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from bresa_agent import atomic
from bresa_agent.experiments import seed_stats
from bresa_agent.experiments.readme_block import readme_with_block
from bresa_agent.experiments.report_groups import CI, Group, discover, setting_names
from bresa_agent.experiments.report_tables import markdown_table
from bresa_agent.training.run_records import read_episodes

OFFLINE_FIGURES = {
    "pretrained/risk_auc": "risk ROC AUC",
    "pretrained/risk_safe_p50": "median risk, safe tuples",
    "pretrained/risk_violation_p50": "median risk, violations",
    "pretrained/safe_above_eps": "safe tuples above eps_safe",
}
"""What ``offline.json`` says of the pretrained Q_risk, and how the tables name it."""
FIRST_REFLEXES = "first episode's reflexes"
HYPOTHESES_BEGIN = "<!-- BEGIN bresa report --hypotheses -->"
HYPOTHESES_END = "<!-- END bresa report --hypotheses -->"
HYPOTHESES_STUDIES = {"maze_hypotheses": True, "maze_hypotheses_probe": False}
"""The results folders the doc's block reports, and whether with the table against the control: the
hypothesis tests, and their pretraining-only probe (one episode: its critic's figures alone)."""


def control_of(study: dict[str, Any]) -> str | None:
    """The study's control setting: its record's ``control``, else (a record written before the key) the
    shipped study file's of the same name, where that names one of the record's settings; None for none."""
    names = [str(s.get("name")) for s in study.get("settings", []) if isinstance(s, dict)]
    control = study.get("control")
    if control is None and study.get("study"):
        from bresa_agent.config import ConfigError
        from bresa_agent.experiments.study_config import find_study

        try:
            control = (yaml.safe_load(find_study(str(study["study"])).read_text()) or {}).get("control")
        except (ConfigError, OSError, yaml.YAMLError, AttributeError):
            control = None
    return str(control) if control is not None and str(control) in names else None


def control_rows(groups: list[Group], control: str) -> list[dict[str, Any]]:
    """Per (setting, method): its group, and per figure (successes, violations) the difference of its mean
    from the control's of the same method (None where either has no seed) and whether the intervals overlap."""
    base = {g.method: g for g in groups if g.setting == control}
    rows = []
    for g in groups:
        c = base.get(g.method)
        diffs = {}
        for key in ("successes", "violations"):
            mine, theirs = g.stats[key], c.stats[key] if c is not None else None
            both = theirs is not None and mine.mean is not None and theirs.mean is not None
            diffs[key] = {
                "delta": mine.mean - theirs.mean if both else None,
                "overlap": seed_stats.overlap_text(mine.interval, theirs.interval) if both else "-",
            }
        rows.append({"group": g, "control": g.setting == control, **diffs})
    return rows


def _figure_cell(figure: seed_stats.SeedFigure) -> str:
    """``mean [low, high]`` of a figure over the seeds ("-" without seeds)."""
    if figure.mean is None:
        return "-"
    interval = figure.interval.text()
    return f"{figure.mean:.2f} " + (interval if figure.interval.exists else f"({interval})")


def _diff_cell(row: dict[str, Any], key: str) -> str:
    if row["control"]:
        return "(the control)"
    d = row[key]
    return "-" if d["delta"] is None else f"{d['delta']:+.2f} (overlap: {d['overlap']})"


def control_table(groups: list[Group], control: str, planned: int | None) -> list[str]:
    """The table of each setting and method against the control."""
    return markdown_table(
        [
            "setting",
            "method",
            "seeds",
            f"successes (mean {CI})",
            f"violations (mean {CI})",
            "successes - control (intervals overlap)",
            "violations - control (intervals overlap)",
        ],
        [
            [
                f"`{r['group'].setting}`",
                r["group"].method,
                f"{r['group'].seeds} of {planned}" if planned else r["group"].seeds,
                _figure_cell(r["group"].stats["successes"]),
                _figure_cell(r["group"].stats["violations"]),
                _diff_cell(r, "successes"),
                _diff_cell(r, "violations"),
            ]
            for r in control_rows(groups, control)
        ],
    )


def critic_figures(groups: list[Group], setting: str) -> dict[str, Any]:
    """Of the setting's Bresa seeds (else its first method's): the seeds read, each ``OFFLINE_FIGURES`` mean
    over their ``offline.json`` and the mean reflexes of their first episode (None where no seed has it)."""
    mine = [g for g in groups if g.setting == setting]
    g = next((g for g in mine if g.method == "bresa"), mine[0] if mine else None)
    seeds = [int(r["seed"]) for r in g.summary["runs"]] if g is not None else []
    values: dict[str, list[float]] = {key: [] for key in [*OFFLINE_FIGURES, FIRST_REFLEXES]}
    for seed in seeds:
        folder = g.dir / f"seed_{seed}"
        try:
            offline = json.loads((folder / "offline.json").read_text())
        except (OSError, ValueError):
            offline = {}
        for key in OFFLINE_FIGURES:
            if isinstance(offline, dict) and isinstance(offline.get(key), (int, float)):
                values[key].append(float(offline[key]))
        first = _first_episode(folder)
        if first is not None:
            values[FIRST_REFLEXES].append(first)
    return {
        "seeds": len(seeds),
        "method": g.method if g is not None else None,
        **{key: float(np.mean(v)) if v else None for key, v in values.items()},
    }


def _first_episode(seed_dir: Path) -> float | None:
    """The reflexes of the seed's first episode (its ``episodes.csv``: ``read_episodes``), or None."""
    try:
        reflexes = read_episodes(seed_dir).get("reflexes")
    except (OSError, ValueError):
        return None
    return float(reflexes[0]) if reflexes is not None and len(reflexes) else None


def critic_table(groups: list[Group]) -> list[str]:
    """Per setting with a seed: the pretrained critic's figures and the first episode's reflexes (means over
    the seeds)."""

    def cell(value: float | None, key: str) -> str:
        if value is None:
            return "-"
        return (
            f"{value:.3f}"
            if key == "pretrained/risk_auc"
            else f"{value:.1f}"
            if key == FIRST_REFLEXES
            else f"{value:.2e}"
        )

    rows = []
    for s in setting_names(groups):
        f = critic_figures(groups, s)
        if not f["seeds"]:
            continue  # a setting not run yet: the table above says so
        rows.append(
            [f"`{s}`", f"{f['seeds']} ({f['method']})", *(cell(f[k], k) for k in [*OFFLINE_FIGURES, FIRST_REFLEXES])]
        )
    if not rows:
        return ["No seed has finished yet.", ""]
    return markdown_table(["setting", "seeds (method)", *OFFLINE_FIGURES.values(), FIRST_REFLEXES], rows)


CRITIC_PROSE = (
    "How the pretrained Q_risk sees the offline tuples (each seed's `offline.json`: the ROC AUC of the "
    "violations over the safe tuples, the median risk of each, the share of safe tuples above eps_safe) and "
    "the reflexes of the first episode (`episodes.csv`), {whose}:"
)


def control_section(groups: list[Group], study: dict[str, Any]) -> list[str]:
    """``report.md``'s section for a study with a control: each setting against it, and the critic's figures."""
    control = control_of(study)
    if control is None:
        return []
    from bresa_agent.experiments.report_groups import planned_seeds

    md = [f"## Each setting against the control (`{control}`)", ""]
    md += [
        f"Per setting and method: the mean over the seeds with its bootstrap {CI}, the difference of the means "
        "from the control's (same method) and whether the two intervals overlap ('no': the change moved the "
        "figure by more than the seeds' spread makes likely; with a handful of seeds, a hint).",
        "",
    ]
    md += control_table(groups, control, planned_seeds(study))
    return md + [CRITIC_PROSE.format(whose="means over the seeds of Bresa's runs"), ""] + critic_table(groups)


def hypotheses_block(results_root: Path) -> str:
    """The block of ``docs/maze_results.md``: ``HYPOTHESES_STUDIES``' tables from ``results_root`` alone, or
    for a folder not there yet, that it is not."""
    from bresa_agent.experiments.report_groups import planned_seeds

    md = [
        "<!-- generated by `bresa report --hypotheses` from results/: rerun it, do not edit the tables -->",
        "",
    ]
    for name, against in HYPOTHESES_STUDIES.items():
        folder = Path(results_root) / name
        groups, study = discover(folder) if (folder / "study.yaml").is_file() else ([], {})
        link = f"[`{name}`](../results/{name})"
        if not groups:
            md += [f"{link}: no results yet (its command is above; then `bresa report --hypotheses`).", ""]
            continue
        control = control_of(study) if against else None
        if control:
            md += [
                f"{link}: {groups[0].summary['episodes']} episodes per seed; each setting against the control "
                f"`{control}`, the mean over the seeds with its bootstrap {CI}:",
                "",
            ]
            md += control_table(groups, control, planned_seeds(study))
        else:
            md += [f"{link}: {groups[0].summary['episodes']} episode(s) per seed.", ""]
        md += [CRITIC_PROSE.format(whose=f"in `{name}`, means over Bresa's seeds"), ""]
        md += critic_table(groups)
    return "\n".join(md).rstrip("\n") + "\n"


def update_doc(doc: Path, results_root: Path | None = None) -> bool:
    """Rewrite ``doc``'s hypotheses block from ``results_root`` (default: ``results`` beside its ``docs``
    folder); whether the file changed. ValueError where its markers are not there once each, in order."""
    doc = Path(doc)
    text = doc.read_text()
    block = hypotheses_block(results_root or doc.absolute().parent.parent / "results")
    new = readme_with_block(text, block, doc, HYPOTHESES_BEGIN, HYPOTHESES_END)
    if new != text:
        atomic.write_text(doc, new)
    return new != text
