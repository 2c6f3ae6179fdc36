"""The (setting, method) groups of runs a report is made of: finding them in a study or results folder, their
figures over the seeds, and Bresa against the baseline per setting.

Everything here reads files and computes; nothing renders. The report's tables, its figures and the README's
block all start from ``discover``'s groups, so they agree on which runs there are and in which order.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from bresa_agent.config import ConfigError, load_run_config, run_config_from_dict
from bresa_agent.experiments import seed_stats
from bresa_agent.out_dir import keep_saved
from bresa_agent.training.run_records import ratio, read_record, read_summary


@dataclass
class Group:
    """One method's runs in one setting (``<setting>/<method>/``): its summary over the seeds and its tests."""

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
        """The success-violation ratio of the mean successes to the mean violations."""
        return ratio(self.summary["mean_successes"], self.summary["mean_violations"])

    @property
    def seeds(self) -> int:
        """The seeds finished so far."""
        return len(self.summary["runs"])

    def mean(self, key: str) -> str:
        """``mean ± std`` of ``key`` over the seeds, or "-" before any seed has finished."""
        return f"{self.summary[f'mean_{key}']:.2f} ± {self.spread(key):.2f}" if self.seeds else "-"

    def spread(self, key: str) -> float:
        """The standard deviation of ``key`` over the seeds (0 before any has finished)."""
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
"""How the tables' headers name the bootstrap interval of a mean."""


def _paper_setup(run_dir: Path) -> bool:
    """Whether the run's config is the task's defaults, however it computes them (``KEPT_ON_RESUME``: how
    its updates got their gradients are the same updates either way, and every run before the settings was
    autograd's)."""
    try:
        run = run_config_from_dict(yaml.safe_load((run_dir / "config.yaml").read_text()))
        return run == keep_saved(run, load_run_config(run.task, run.method), lambda key: False)
    except (OSError, ConfigError, KeyError, TypeError, yaml.YAMLError):
        return False


def planned_seeds(study: dict[str, Any]) -> int | None:
    """How many seeds the study's record plans (its ``seeds``: a list of them or a count), or None."""
    seeds = study.get("seeds")
    return len(seeds) if isinstance(seeds, list) else seeds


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


def setting_names(groups: list[Group]) -> list[str]:
    """The groups' settings, once each, in the groups' order (the study file's)."""
    return list(dict.fromkeys(g.setting for g in groups))


def improvement(bresa: float, baseline: float) -> float | None:
    """Bresa's success-violation ratio over the baseline's, in % over 100 (None when the baseline's is 0)."""
    return (bresa / baseline - 1.0) * 100.0 if baseline > 0 else None


def method_pairs(groups: list[Group]) -> list[tuple[str, Group, Group]]:
    """(setting, Bresa's group, the baseline's) for each setting with both and a seed in each."""
    pairs = []
    for s in setting_names(groups):
        by = {g.method: g for g in groups if g.setting == s and g.seeds}
        if "bresa" in by and "baseline" in by:
            pairs.append((s, by["bresa"], by["baseline"]))
    return pairs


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
        for s, b, base in method_pairs(groups)
        for key in STAT_FIGURES
    ]
