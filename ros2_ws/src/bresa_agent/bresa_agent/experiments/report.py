"""``bresa report DIR``: ``DIR/report.md`` and ``DIR/figures/*.png`` from a study (or from `bresa train` runs).

The figures of the paper's evaluation: successes, violations and their ratio per method for each setting
(Fig. 5), the success-violation ratio over the settings of a parameter study (Fig. 6), cumulative
learning curves with their spread over seeds (Fig. 8), the model test (Table I) where the study ran one,
our numbers beside the paper's, with Bresa's improvement over the baseline per setting, and where the
training time went (the updates' matrix products at this machine's peak rate against the wall time). Each
figure over the seeds comes with its bootstrap 95% interval and interquartile mean (``seed_stats``), and each
comparison of Bresa with the baseline says whether their intervals overlap; ``--json`` prints those
statistics as one JSON object.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import yaml

from bresa_agent import atomic
from bresa_agent.config import ConfigError, load_run_config, run_config_from_dict
from bresa_agent.experiments import seed_stats
from bresa_agent.out_dir import keep_saved
from bresa_agent.training.run_records import (
    TIMING_KEYS,
    cumulative,
    ratio,
    read_episodes,
    read_record,
    read_summary,
    seed_dirs,
)

PAPER_MEANS = {  # (successes, violations), means over the seeds
    "nav": {"bresa": (61.75, 1.08), "baseline": (12.50, 2.08)},  # Sec. IV-B.1c: 12 seeds x 120 episodes
    "maze": {"bresa": (81.6, 165.6), "baseline": (10.5, 271.1)},  # Sec. IV-B.2c: 12 seeds x 500 episodes
}
PAPER_SEEDS = {"nav": 12, "maze": 12}
"""Seeds of the paper's main experiments (Sec. IV-B.1b, IV-B.2b)."""
PAPER_SIGMA_IMPROVEMENT = {0.02: 292.0, 0.04: 750.0, 0.08: 656.0}
"""Sec. IV-C.2: Bresa's success-violation ratio over the baseline's, in % over 100, 20 seeds."""
PAPER_MODEL_TEST = {"runs": 200, "successes": 196, "violations": 2, "ratio": 98.0, "success_rate": 0.98}
"""Table I: the maze model test of Bresa's best seed."""
PAPER_REAL_WORLD = {"runs": 10, "successes": 10, "violations": 0, "success_rate": 1.0}
"""Table I (real world, Sec. IV-E): 10 consecutive runs on the robot with added obstacles and human
perturbation, of the best seed trained on to 1,500 episodes (the paper gives no ratio)."""
COLORS = {"bresa": "tab:orange", "baseline": "tab:blue"}


@dataclass
class Group:
    setting: str
    method: str
    dir: Path
    summary: dict[str, Any]
    paper_setup: bool
    """The run's config is the paper's main experiment (the task defaults of the method)."""
    evaluate: dict[str, Any] | None = None
    perturbation: dict[str, Any] | None = None
    """``perturbation.json``: the model test with pushes on the peg, per force."""

    @property
    def ratio(self) -> float:
        return ratio(self.summary["mean_successes"], self.summary["mean_violations"])

    @property
    def seeds(self) -> int:
        return len(self.summary["runs"])

    def mean(self, key: str) -> str:
        """``mean ± std`` of ``key`` over the seeds, or "-" before any seed has finished."""
        return f"{self.summary[f'mean_{key}']:.2f} ± {self.spread(key):.2f}" if self.seeds else "-"

    def spread(self, key: str) -> float:
        values = [r[key] for r in self.summary["runs"]]
        return float(np.std(values)) if values else 0.0

    @cached_property
    def stats(self) -> dict[str, seed_stats.SeedFigure]:
        """``STAT_FIGURES`` over the seeds: successes and violations (mean, std, IQM, the bootstrap 95%
        interval of the mean), and their ratio (of the means; its IQM is the ratio of the IQMs)."""
        s, v = ([float(r[k]) for r in self.summary["runs"]] for k in ("successes", "violations"))
        return {
            "successes": seed_stats.describe(s),
            "violations": seed_stats.describe(v),
            "ratio": seed_stats.describe_ratio(s, v),
        }


STAT_FIGURES = ("successes", "violations", "ratio")
"""The figures the report gives intervals for: those of its tables that are made of the seeds."""
CI = f"{seed_stats.CONFIDENCE:.0%} CI"


def _iqm(figure: seed_stats.SeedFigure) -> str:
    return "-" if figure.iqm is None else f"{figure.iqm:.2f}"


def _paper_setup(run_dir: Path) -> bool:
    """Whether the run's config is the task's defaults, however it computes them (``KEPT_ON_RESUME``: how
    its updates got their gradients are the same updates either way, and every run before the settings was
    autograd's)."""
    try:
        run = run_config_from_dict(yaml.safe_load((run_dir / "config.yaml").read_text()))
        return run == keep_saved(run, load_run_config(run.task, run.method), lambda key: False)
    except (OSError, ConfigError, KeyError, TypeError, yaml.YAMLError):
        return False


def discover(root: Path) -> tuple[list[Group], dict[str, Any]]:
    """The (setting, method) runs under ``root``: ``<setting>/<method>/summary.json`` of a study,
    ``<method>/summary.json`` of `bresa train` runs side by side, or ``root`` itself, one `bresa train`
    run (setting "runs"); and the study's record."""
    root = Path(root)
    study = _record(root / "study.yaml", yaml.safe_load) if (root / "study.yaml").is_file() else {}
    settings = study.get("settings", [])
    if not isinstance(settings, list) or not all(isinstance(s, dict) and "name" in s for s in settings):
        raise ValueError(f"{root / 'study.yaml'}: its settings are not a list of named settings")
    order = [str(s["name"]) for s in settings]
    groups, left_out = [], set()
    paths = [*root.glob("*/*/summary.json"), *root.glob("*/summary.json")]
    if not paths and (root / "summary.json").is_file():  # one `bresa train` run
        paths = [root / "summary.json"]
    for path in paths:
        summary = read_summary(path.parent)
        if "method" not in summary or "runs" not in summary:
            continue
        setting = "runs" if root in (path.parent, path.parent.parent) else path.parent.parent.name
        if order and setting not in order:  # a setting the study no longer has (its file was changed)
            left_out.add(setting)
            continue
        tests = [path.parent / name for name in ("evaluate.json", "perturbation.json")]
        groups.append(
            Group(
                setting,
                summary["method"],
                path.parent,
                summary,
                _paper_setup(path.parent),
                *(_record(p, json.loads) if p.is_file() else None for p in tests),
            )
        )
    methods = ["bresa", "baseline"]
    groups.sort(
        key=lambda g: (
            order.index(g.setting) if g.setting in order else len(order),
            g.setting,
            methods.index(g.method) if g.method in methods else 2,
        )
    )
    if (root / "study.json").is_file():
        study["record"] = _record(root / "study.json", json.loads)
    study["left_out"] = sorted(left_out)
    return groups, study


def _record(path: Path, parse) -> dict[str, Any]:
    """``study.yaml`` or ``study.json``, a mapping, or ConfigError (a ValueError) naming the file."""
    data = read_record(path, parse)
    if not isinstance(data, dict):
        raise ValueError(f"{path} is not a study's file (not a mapping)")
    return data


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


def improvement(bresa: float, baseline: float) -> float | None:
    """Bresa's success-violation ratio over the baseline's, in % over 100 (None when the baseline's is 0)."""
    return (bresa / baseline - 1.0) * 100.0 if baseline > 0 else None


def _pct(value: float | None) -> str:
    return "n/a" if value is None else f"{value:+.0f}%"


def _settings(groups: list[Group]) -> list[str]:
    return list(dict.fromkeys(g.setting for g in groups))


def plot_parameter_study(groups: list[Group], out: Path, xlabel: str) -> Path:
    """Fig. 6: the success-violation ratio per setting (x) and method (bars)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    settings = _settings(groups)
    methods = list(dict.fromkeys(g.method for g in groups))
    width = 0.8 / len(methods)
    fig, ax = plt.subplots(figsize=(max(5.0, 1.3 * len(settings) + 2), 3.6))
    x = np.arange(len(settings))
    for i, method in enumerate(methods):
        by_setting = {g.setting: g.ratio for g in groups if g.method == method}
        ax.bar(
            x + (i - (len(methods) - 1) / 2) * width,
            [by_setting.get(s, 0.0) for s in settings],
            width,
            label=method,
            color=COLORS.get(method),
        )
    ax.set_xticks(x, settings, rotation=20 if len(settings) > 4 else 0)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("success / violation")
    ax.grid(axis="y", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    atomic.save_figure(out, fig, dpi=120)
    plt.close(fig)
    return out


def plot_curves(groups: list[Group], out: Path, title: str) -> Path | None:
    """Fig. 8: cumulative successes and violations over episodes per method, mean and min-max over seeds."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    drawn = False
    for g in groups:
        for ax, column, label in zip(axes, ("success", "violation"), ("successes", "violations")):
            try:
                c = cumulative(g.dir, column)
            except FileNotFoundError:
                continue
            drawn = True
            x = np.arange(1, c.shape[1] + 1)
            ax.plot(x, c.mean(0), color=COLORS.get(g.method), label=f"{g.method} (mean of {c.shape[0]} seeds)")
            ax.fill_between(x, c.min(0), c.max(0), color=COLORS.get(g.method), alpha=0.2)
            ax.set_xlabel("episode")
            ax.set_ylabel(f"cumulative {label}")
    if not drawn:
        plt.close(fig)
        return None
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(loc="upper left")
    fig.suptitle(title)
    fig.tight_layout()
    atomic.save_figure(out, fig, dpi=120)
    plt.close(fig)
    return out


def _table(head: Sequence[str], rows: Sequence[Sequence[Any]]) -> list[str]:
    return [
        "| " + " | ".join(head) + " |",
        "|" + "|".join("---" for _ in head) + "|",
        *("| " + " | ".join(str(c) for c in row) + " |" for row in rows),
        "",
    ]


def compute_rows(groups: list[Group], peak_gflops: float) -> list[list[Any]]:
    """Per (setting, method): the finished seeds' decisions, their agent updates (a seed updates from its
    ``learning_starts``-th decision on: each seed's decisions less ``learning_starts``, at least 0) and
    pretraining steps, the updates' product FLOPs (``flops.update_flops`` of the run's config), the floor
    they make at ``peak_gflops`` on one core, the training's wall time (the seeds' ``wall_s``), its parts
    where the seeds timed them (offline data, pretraining, the online updates, the rest:
    ``run_records.TIMING_KEYS``), its multiple of the floor, and how its updates got their gradients (the
    same updates, at other speeds: groups of one study can differ, where a rerun added some). A group
    whose ``config.yaml`` does not load gets a row that says so."""
    from bresa_agent.bench.flops import floor_s, update_flops

    counted: dict[str, tuple[int, int]] = {}
    rows = []
    for g in groups:
        dirs = seed_dirs(g.dir)
        if not dirs:
            continue
        seed_decisions = [int(read_episodes(d).get("decisions", np.zeros(0)).sum()) for d in dirs]  # (empty: 0)
        try:
            run = run_config_from_dict(yaml.safe_load((g.dir / "config.yaml").read_text()))
        except (OSError, yaml.YAMLError, ConfigError, TypeError, KeyError, AttributeError) as exc:
            why = f"config.yaml: {type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"
            rows.append([g.setting, g.method, len(dirs), sum(seed_decisions), why, *["-"] * 10])
            continue
        cache_key = yaml.safe_dump({"task": run.task, "env": vars(run.env), "agent": vars(run.agent)})
        if cache_key not in counted:
            counted[cache_key] = update_flops(run)
        update_flop, safety_flop = counted[cache_key]
        updates = sum(max(0, n - run.agent.learning_starts) for n in seed_decisions)
        pretrain = run.agent.pretrain_steps * len(dirs)
        floor = floor_s(updates, pretrain, update_flop, safety_flop, peak_gflops)
        finished = {int(d.name.split("_")[1]) for d in dirs}
        runs = [r for r in g.summary["runs"] if int(r["seed"]) in finished]
        wall = sum(r["wall_s"] for r in runs)
        if all(k in r for r in runs for k in TIMING_KEYS):
            parts = [sum(r[k] for r in runs) for k in TIMING_KEYS]
            parts = [_num(p) for p in (*parts, wall - sum(parts))]
        else:  # trained before the parts were timed
            parts = ["-"] * (len(TIMING_KEYS) + 1)
        rows.append(
            [
                g.setting,
                g.method,
                len(dirs),
                sum(seed_decisions),
                updates,
                pretrain,
                _num((updates * update_flop + pretrain * safety_flop) / 1e12),
                _num(floor),
                _num(wall),
                *parts,
                f"{_num(wall / floor)}x" if floor > 0 else "-",
                _updates(run.agent),
            ]
        )
    return rows


def _updates(agent) -> str:
    """How the SAC and safety updates got their gradients: ``explicit`` where both alike, else each."""
    same = agent.sac_update == agent.safety_update
    return agent.sac_update if same else f"SAC {agent.sac_update}, safety {agent.safety_update}"


def _num(x: float) -> str:
    """A figure to three significant digits, without an exponent for the large ones."""
    return f"{x:.0f}" if abs(x) >= 100 else f"{x:.3g}"


def write_report(root: Path) -> Path:
    """Render ``root/report.md`` and its figures; raises FileNotFoundError when ``root`` holds no run. ``root``
    is a study directory or its ``results/<study>`` folder (``bresa results export``): every table and figure
    comes from the summaries, episode tables, configs and tests' JSON, none from a checkpoint."""
    return render_report(root)[0]


def render_report(root: Path) -> tuple[Path, dict[str, Any]]:
    """``write_report``, and the report's statistics over the seeds (``statistics``)."""
    root = Path(root)
    groups, study = discover(root)
    if not groups:
        raise FileNotFoundError(
            f"{root} holds no run: no <setting>/<method>/summary.json of its study.yaml's "
            "settings (`bresa study`), nor <method>/summary.json or summary.json (`bresa train`)"
        )
    figures = root / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    md = [
        *_header(root, groups, study),
        *_fig5(groups, figures),
        *_overlaps(groups),
        *_fig6(groups, study, figures),
        *_fig8(groups, figures),
        *_table1(groups),
        *_compute(groups),
        *_beside_paper(groups),
    ]
    out = root / "report.md"
    atomic.write_text(out, "\n".join(md))
    return out, statistics(root, groups, study)


def statistics(root: Path, groups: list[Group], study: dict[str, Any]) -> dict[str, Any]:
    """What ``--json`` prints: per (setting, method) each of ``STAT_FIGURES`` (mean, std, IQM and the
    bootstrap interval ``ci95``: low, high, seeds, method), and per setting with both methods and per figure
    whether Bresa's and the baseline's intervals overlap (null where either has none)."""
    return {
        "study": study.get("study", root.name),
        "task": groups[0].summary["task"],
        "episodes": groups[0].summary["episodes"],
        "confidence": seed_stats.CONFIDENCE,
        "resamples": seed_stats.RESAMPLES,
        "bootstrap_seed": seed_stats.SEED,
        "groups": [
            {
                "setting": g.setting,
                "method": g.method,
                "seeds": g.seeds,
                **{key: g.stats[key].as_dict() for key in STAT_FIGURES},
            }
            for g in groups
        ],
        "comparisons": [
            {
                "setting": r["setting"],
                "figure": r["figure"],
                "bresa": r["bresa"].as_dict(),
                "baseline": r["baseline"].as_dict(),
                "overlap": r["overlap"],
            }
            for r in comparison_rows(groups)
        ],
    }


def _header(root: Path, groups: list[Group], study: dict[str, Any]) -> list[str]:
    """The title, what the study is, its wall time, and what is missing from it."""
    settings = _settings(groups)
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
    planned = study.get("seeds")
    planned = len(planned) if isinstance(planned, list) else planned
    if isinstance(planned, int) and any(g.seeds < planned for g in groups):
        done = ", ".join(f"{g.setting}/{g.method} {g.seeds}" for g in groups)
        md += [
            f"**Partial study**: seeds finished of the {planned} planned per setting and method: {done}. "
            "Rerun the `bresa study` command to finish it (finished jobs are skipped), then this report.",
            "",
        ]
    return md


def _fig5(groups: list[Group], figures: Path) -> list[str]:
    from bresa_agent.training.plots import plot_comparison

    md = ["## Successes, violations and their ratio per setting (Fig. 5)", ""]
    md += [
        f"Over the seeds: mean ± std, the bootstrap {seed_stats.CONFIDENCE:.0%} confidence interval of the mean "
        f"({CI}: BCa, {seed_stats.RESAMPLES} resamples from a generator seeded {seed_stats.SEED}; `none (1 seed)` "
        "with one seed, `degenerate` where every resample gives the same value) and the interquartile mean (IQM, the "
        "mean of the middle half of the seeds). The ratio is that of the means, violations floored at 1; its "
        "interval resamples the seeds' (successes, violations) as pairs, its IQM is the ratio of the IQMs.",
        "",
    ]
    md += _table(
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
    for s in _settings(groups):
        members = [g for g in groups if g.setting == s and g.summary["runs"]]
        if members:
            path = plot_comparison([g.summary for g in members], figures / f"fig5_{s}.png")
            md += [f"![Fig. 5, {s}](figures/{path.name})", ""]
    return md


def _pairs(groups: list[Group]) -> list[tuple[str, Group, Group]]:
    """(setting, Bresa's group, the baseline's) for each setting with both and a seed in each."""
    pairs = []
    for s in _settings(groups):
        by = {g.method: g for g in groups if g.setting == s and g.seeds}
        if "bresa" in by and "baseline" in by:
            pairs.append((s, by["bresa"], by["baseline"]))
    return pairs


def _mean_cell(figure: seed_stats.SeedFigure) -> str:
    return "-" if figure.mean is None else f"{figure.mean:.2f}"


def comparison_rows(groups: list[Group]) -> list[dict[str, Any]]:
    """Per setting with both methods and per ``STAT_FIGURES``: each method's figure and whether the two
    intervals overlap (None where either has none)."""
    return [
        {
            "setting": s,
            "figure": key,
            "bresa": b.stats[key],
            "baseline": base.stats[key],
            "overlap": seed_stats.overlap(b.stats[key].interval, base.stats[key].interval),
        }
        for s, b, base in _pairs(groups)
        for key in STAT_FIGURES
    ]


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
    return md + _table(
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


def _fig6(groups: list[Group], study: dict[str, Any], figures: Path) -> list[str]:
    """Fig. 6 and Bresa's improvement over the baseline per setting, beside the paper's."""
    sweep, task = study.get("sweep_key"), groups[0].summary["task"]
    md = ["## Success-violation ratio per setting and method (Fig. 6)", ""]
    path = plot_parameter_study(groups, figures / "fig6_ratio.png", f"setting ({sweep})" if sweep else "setting")
    md += [f"![Fig. 6](figures/{path.name})", ""]
    values = {s["name"]: s.get("value") for s in study.get("settings", [])}
    rows = []
    for s, bresa, baseline in _pairs(groups):
        by = {"bresa": bresa, "baseline": baseline}
        paper = None
        if sweep == "env.sigma" and task == "nav" and values.get(s) in PAPER_SIGMA_IMPROVEMENT:
            paper = f"{PAPER_SIGMA_IMPROVEMENT[values[s]]:+.0f}% (Sec. IV-C.2)"
        elif by["bresa"].paper_setup and by["baseline"].paper_setup and task in PAPER_MEANS:
            p = PAPER_MEANS[task]
            paper = _pct(improvement(ratio(*p["bresa"]), ratio(*p["baseline"]))) + " (from the paper's means)"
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
        md += _table(
            [
                "setting",
                "Bresa ratio",
                "baseline ratio",
                "improvement (ours)",
                "improvement (paper)",
                f"Bresa ratio {CI}",
                f"baseline ratio {CI}",
                "intervals overlap",
            ],
            rows,
        )
    return md


def _fig8(groups: list[Group], figures: Path) -> list[str]:
    md = ["## Cumulative learning curves, mean and min-max over seeds (Fig. 8)", ""]
    for s in _settings(groups):
        path = plot_curves(
            [g for g in groups if g.setting == s], figures / f"fig8_{s}.png", f"{groups[0].summary['task']}, {s}"
        )
        if path:
            md += [f"![Fig. 8, {s}](figures/{path.name})", ""]
    return md


def _count(result: dict[str, Any], key: str) -> str:
    """A test's count, or "-" where its file predates it (reflexes were not counted at first)."""
    return str(result[key]) if key in result else "-"


def table1_rows(
    groups: list[Group], label=lambda g: f"ours: {g.setting} / {g.method}", paper: bool = True
) -> list[list[Any]]:
    """Table I: each model test and its perturbation levels (reflexes after the paper's columns), then the
    paper's rows: its model test in simulation and its real-world test (obstacles and human pushes)."""
    rows = []
    for g in (g for g in groups if g.evaluate or g.perturbation):
        for test, result in _tests(g):
            rows.append(
                [
                    label(g),
                    test,
                    result["seed"],
                    result["runs"],
                    result["successes"],
                    result["violations"],
                    f"{result['ratio']:.2f}",
                    f"{100 * result['success_rate']:.1f}%",
                    _count(result, "reflexes"),
                ]
            )
    pm, real = PAPER_MODEL_TEST, PAPER_REAL_WORLD
    if not paper:
        return rows
    return [
        *rows,
        [
            "paper (maze, Bresa's best seed)",
            "model test, simulation",
            "-",
            pm["runs"],
            pm["successes"],
            pm["violations"],
            f"{pm['ratio']:.0f}",
            f"{100 * pm['success_rate']:.0f}%",
            "-",
        ],
        [
            "paper (maze, trained 1,500 episodes)",
            "real world: obstacles, human perturbation",
            "-",
            real["runs"],
            real["successes"],
            real["violations"],
            "-",
            f"{100 * real['success_rate']:.0f}%",
            "-",
        ],
    ]


TABLE1_HEAD = ["", "test", "trained seed", "total runs", "success", "violation", "ratio", "success rate", "reflexes"]


def _tests(g: Group) -> list[tuple[str, dict[str, Any]]]:
    """The group's model test and its perturbation levels, each (what it is, its result)."""
    tests = [("model test", g.evaluate)] if g.evaluate else []
    p = g.perturbation or {}
    for level in p.get("levels", []):
        tests.append(
            (
                f"pushes of {level['push_force']:g} N ({p['push_rate']:g}/s, {p['push_duration']:g} s each)",
                {"seed": p["seed"], **level},
            )
        )
    return tests


def _table1(groups: list[Group]) -> list[str]:
    if not any(g.evaluate or g.perturbation for g in groups):
        return []
    md = ["## Model test (Table I)", ""]
    if any(g.perturbation for g in groups):
        md += [
            "The perturbation test is the model test with random pushes on the peg (`env.push_force`, a "
            "Poisson rate per simulated second, each push for a fixed time), the paper's stick test in "
            "simulation; the paper's pushes were by hand, on the robot.",
            "",
        ]
    return md + _table(TABLE1_HEAD, table1_rows(groups))


def _compute(groups: list[Group]) -> list[str]:
    from bresa_agent.bench.flops import matmul_peak_gflops

    peak = matmul_peak_gflops()
    md = ["## Compute: where the training time went", ""]
    md += [
        f"Every decision of a training episode from a seed's learning_starts-th on is one agent update (SAC, "
        f"Q_risk, pi_rec) and every offline "
        f"pretraining step one safety update (Q_risk, pi_rec); their matrix products (counted with torch's "
        f"FlopCounterMode for the run's networks and batch) at this machine's peak float32 product rate, "
        f"{peak:.0f} GFLOP/s on one core (measured for this report: `bresa_agent.bench.flops`), are the floor below "
        f"which no implementation trains on one core. The rest of the wall time is the updates' element-wise "
        f"work, the env, the critic's checks and the offline data; a study on W workers takes at least the "
        f"sum of its floors over W. The wall time's parts, where the seeds timed them: collecting (or loading) "
        f"the offline data, pretraining, the online updates, and the rest (the env, the critic's checks, "
        f"logging, checkpoints). (The runs may have trained on another machine, or beside other work.)",
        "",
    ]
    return md + _table(
        [
            "setting",
            "method",
            "seeds",
            "decisions",
            "agent updates",
            "pretraining steps",
            "TFLOP",
            "floor s",
            "train wall s",
            "offline data s",
            "pretraining s",
            "updates s",
            "rest s",
            "wall / floor",
            "updates",
        ],
        compute_rows(groups, peak),
    )


def _beside_paper(groups: list[Group]) -> list[str]:
    task = groups[0].summary["task"]
    ref = PAPER_MEANS.get(task, {})
    md = ["## Our numbers beside the paper's", ""]
    md += [
        f"The paper's numbers are those of its main {task} experiment (Sec. IV-B); "
        "'paper setup' says whether the run's config is that experiment's (the task defaults); the last "
        f"column, whether the paper's mean successes and violations lie inside our {CI}s of the means.",
        "",
    ]
    return md + _table(
        [
            "setting",
            "method",
            "successes",
            "violations",
            "ratio",
            "paper successes",
            "paper violations",
            "paper ratio",
            "paper setup",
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
                "yes" if g.paper_setup else "no",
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


README_BEGIN = "<!-- BEGIN bresa report --readme -->"
README_END = "<!-- END bresa report --readme -->"
README_STUDIES = {"maze": ("maze_main", "maze_paper"), "nav": ("nav_main",)}
"""The results folders the README's block reports, per task: the shipped defaults' main study first."""
README_TITLES = {"maze": "**Maze** (Sec. IV-B.2, Table I)", "nav": "**Navigation** (Sec. IV-B.1)"}


def _study_label(name: str, g: Group, many: bool) -> str:
    return f"[`{name}`](results/{name})" + (f" `{g.setting}`" if many else "")


def readme_block(results_root: Path) -> str:
    """The README's result tables, from the ``results/<study>`` folders under ``results_root`` alone (no
    timing, nothing of this machine): per task, each study's successes and violations in training (mean ±
    std over the seeds finished so far, the paper's means beside them) and, on the maze, Table I's model
    test and perturbation test beside the paper's rows."""
    md = ["<!-- generated by `bresa report --readme` from results/: rerun it, do not edit the tables -->", ""]
    for task, names in README_STUDIES.items():
        found = [
            (n, *discover(Path(results_root) / n)) for n in names if (Path(results_root) / n / "study.yaml").is_file()
        ]
        found = [(n, groups, study) for n, groups, study in found if groups]
        if not found:
            md += _readme_none(task)
            continue
        md += [
            f"{README_TITLES[task]}: successes and violations per seed in {found[0][1][0].summary['episodes']} "
            "training episodes, mean ± std over the seeds finished so far; the paper's means beside them.",
            "",
        ]
        md += _table(
            ["study", "method", "seeds", "successes", "violations", "paper successes", "paper violations"],
            [
                _readme_row(task, name, g, study, len(_settings(groups)) > 1)
                for name, groups, study in found
                for g in groups
            ],
        )
        tests = [row for name, groups, _ in found for row in table1_rows(groups, _labeller(name, groups), paper=False)]
        if tests:
            md += [
                "The model test of Bresa's best seed (no learning, deterministic task policy) and the "
                "perturbation test (the same with random pushes on the peg), beside the paper's Table I:",
                "",
            ]
            md += _table(TABLE1_HEAD, [*tests, *table1_rows([], paper=True)])
    return "\n".join(md).rstrip("\n") + "\n"


def _labeller(name: str, groups: list[Group]):
    """How the README's Table I names a group of the study ``name``."""
    many = len(_settings(groups)) > 1
    return lambda g: _study_label(name, g, many)


def _readme_none(task: str) -> list[str]:
    """A task without results yet: how they get there, and the paper's numbers to compare them with."""
    name = README_STUDIES[task][0]
    md = [
        f"{README_TITLES[task]}: no results in `results/` yet (earlier runs: [docs/{task}_results.md]"
        f"(docs/{task}_results.md)); `bresa study {name} --out runs/{name} --results results/{name} --commit` "
        "commits them seed by seed. The paper's, per seed (mean over its seeds):",
        "",
    ]
    md += _table(
        ["the paper", "seeds", "successes", "violations"],
        [[method, PAPER_SEEDS[task], f"{s:g}", f"{v:g}"] for method, (s, v) in PAPER_MEANS[task].items()],
    )
    return md + (_table(TABLE1_HEAD, table1_rows([], paper=True)) if task == "maze" else [])


def _readme_row(task: str, name: str, g: Group, study: dict[str, Any], many: bool) -> list[Any]:
    planned = study.get("seeds")
    planned = len(planned) if isinstance(planned, list) else planned
    paper = PAPER_MEANS.get(task, {}).get(g.method)
    return [
        _study_label(name, g, many),
        g.method,
        f"{g.seeds} of {planned}" if planned else g.seeds,
        g.mean("successes"),
        g.mean("violations"),
        *([f"{v:g}" for v in paper] if paper else ["-", "-"]),
    ]


def readme_with_block(text: str, block: str, path: Path) -> str:
    """``text`` (a README) with the lines between its marker lines replaced by ``block``; ValueError
    where the markers are not there, once each, in order."""
    lines = text.splitlines(keepends=True)
    begin = [i for i, line in enumerate(lines) if line.strip() == README_BEGIN]
    end = [i for i, line in enumerate(lines) if line.strip() == README_END]
    if len(begin) != 1 or len(end) != 1 or begin[0] > end[0]:
        raise ValueError(
            f"{path} needs the lines {README_BEGIN} and {README_END}, once each and in this order, "
            "around the block that `bresa report --readme` writes"
        )
    return "".join([*lines[: begin[0] + 1], block, *lines[end[0] :]])


def update_readme(readme: Path, results_root: Path | None = None) -> bool:
    """Rewrite ``readme``'s generated block from ``results_root`` (default: the ``results`` folder beside it);
    whether the file changed."""
    readme = Path(readme)
    text = readme.read_text()
    new = readme_with_block(text, readme_block(results_root or readme.parent / "results"), readme)
    if new != text:
        atomic.write_text(readme, new)
    return new != text


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="bresa report", description=__doc__.splitlines()[0])
    p.add_argument(
        "dir",
        type=Path,
        nargs="?",
        default=None,
        help="a `bresa study` output directory or its results folder (results/<study>), `bresa train` "
        "runs side by side, or one",
    )
    p.add_argument(
        "--readme",
        type=Path,
        nargs="?",
        const=Path("README.md"),
        default=None,
        metavar="README",
        help="rewrite the result tables of README (default README.md) between its lines "
        f"{README_BEGIN} and {README_END}, from the results/ folder beside it",
    )
    p.add_argument(
        "--json",
        action="store_true",
        help="print the statistics over the seeds (per setting and method: mean, std, IQM, bootstrap 95%% "
        "interval; per comparison: whether the intervals overlap) as one JSON object; DIR/report.md is "
        "written as without it",
    )
    args = p.parse_args(argv)
    if args.dir is None and args.readme is None:
        p.error("give a directory to report, or --readme")
    if args.json and args.dir is None:
        p.error("--json reports a directory: give DIR")
    say = (lambda line: print(line, file=sys.stderr)) if args.json else print  # (stdout: the JSON alone)
    try:
        if args.dir is not None:
            out, stats = render_report(args.dir)
            say(f"report: {out} (figures in {out.parent / 'figures'})")
            if args.json:
                print(json.dumps({"report": str(out), **stats}, indent=2))
        if args.readme is not None:
            changed = update_readme(args.readme)
            say(
                f"{args.readme}: result tables {'rewritten' if changed else 'up to date'} "
                f"(from {args.readme.parent / 'results'})"
            )
    except (FileNotFoundError, ValueError) as exc:
        print(f"bresa report: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
