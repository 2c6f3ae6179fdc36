"""The (setting, method) groups of runs a report is made of: finding them in a study or results folder, their
figures over the seeds, and Bresa against the baseline per setting.

Everything here reads files and computes; nothing renders. The report's tables, its figures and the README's
block all start from ``discover``'s groups, so they agree on which runs there are and in which order.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import cache, cached_property
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from bresa_agent.config import ConfigError, RunConfig, load_run_config, run_config_from_dict
from bresa_agent.experiments import seed_stats
from bresa_agent.experiments.study_config import record_trains
from bresa_agent.out_dir import keep_saved
from bresa_agent.training.run_records import best_of, ratio, read_record, read_summary


@dataclass
class Group:
    """One method's runs in one setting (``<setting>/<method>/``): its summary over the seeds and its tests."""

    setting: str
    method: str
    dir: Path
    summary: dict[str, Any]
    setup: str
    """Which main experiment the run's config is (``run_setup``): ``both``, ``paper``, ``defaults`` or
    ``other``."""
    evaluate: dict[str, Any] | None = None
    perturbation: dict[str, Any] | None = None
    """``perturbation.json``: the model test with pushes on the peg, per force."""
    refused: tuple[str, ...] = ()
    """Why a test's file of the group is not rendered as Table I (``study_tests``): not the study's test."""
    planned_forces: tuple[float, ...] = ()
    """The push forces of the study's perturbation test (its ``perturbation_test``), for its rows not run yet."""

    @property
    def main_experiment(self) -> bool:
        """Whether the run is the task's main experiment, with the paper's settings or the shipped defaults."""
        return self.setup != "other"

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


PAPER_STUDIES = {"maze": ("maze_paper", "paper")}
"""The study and setting that run the paper's settings where the task's shipped defaults depart from them
(the maze: ``config/maze.yaml`` with every departure set back). A task not named here (nav) ships the
paper's values as its defaults."""
SETUP_LABELS = {
    "both": "the paper's settings (the shipped defaults)",
    "paper": "the paper's settings",
    "defaults": "the shipped defaults (not the paper's)",
    "other": "neither",
}
"""How the report names a ``Group.setup``."""


@cache
def paper_config(task: str, method: str) -> RunConfig:
    """The paper's main experiment for ``method``: the task's defaults, or on a task of ``PAPER_STUDIES`` its
    study's setting (the study file's ``set`` and the setting's, read from the shipped file)."""
    if task not in PAPER_STUDIES:
        return load_run_config(task, method)
    from bresa_agent.experiments.study_config import find_study, parse_study

    name, setting = PAPER_STUDIES[task]
    path = find_study(name)
    study = parse_study(yaml.safe_load(path.read_text()), str(path))
    (chosen,) = [s for s in study.settings if s.name == setting]
    return load_run_config(task, method, overrides=study.overrides(chosen), episodes=study.episodes)


def run_setup(run_dir: Path) -> str:
    """Which main experiment the run's config is: ``both`` (the shipped defaults, which are the paper's
    settings), ``paper`` (the paper's settings, ``paper_config``), ``defaults`` (the shipped defaults, which
    depart from the paper's) or ``other``; however it computes them (``KEPT_ON_RESUME``: how its updates got
    their gradients are the same updates either way, and every run before the settings was autograd's)."""
    try:
        run = run_config_from_dict(yaml.safe_load((run_dir / "config.yaml").read_text()))
        defaults, paper = load_run_config(run.task, run.method), paper_config(run.task, run.method)
    except (OSError, ConfigError, KeyError, TypeError, ValueError, yaml.YAMLError):
        return "other"
    same = [run == keep_saved(run, target, lambda key: False) for target in (defaults, paper)]
    if same[0]:
        return "defaults" if run.task in PAPER_STUDIES else "both"
    return "paper" if same[1] else "other"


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
        if not record_trains(study, setting, summary["method"]):
            continue  # a method the setting does not train (an empty folder of a study run before it said so)
        tests = [path.parent / name for name in ("evaluate.json", "perturbation.json")]
        evaluate, perturbation, refused = study_tests(
            summary, study, *(_record(p, json.loads) if p.is_file() else None for p in tests)
        )
        pt = study.get("perturbation_test") if isinstance(study.get("perturbation_test"), dict) else {}
        groups.append(
            Group(
                setting,
                summary["method"],
                path.parent,
                summary,
                run_setup(path.parent),
                evaluate,
                perturbation,
                refused,
                tuple(pt.get("forces") or ()),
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


def study_tests(
    summary: dict[str, Any], study: dict[str, Any], evaluate: dict | None, perturbation: dict | None
) -> tuple[dict | None, dict | None, tuple[str, ...]]:
    """The group's ``evaluate.json`` and ``perturbation.json`` where each is the study's model test (of the
    best seed, deterministic, with the study's runs and test seed: what ``bresa study`` runs), else None with
    why: a ``bresa evaluate --seed K`` or ``--stochastic`` of the run writes the same file."""
    runs = summary.get("runs") or []
    best = best_of(runs) if runs else None
    mt = study.get("model_test") if isinstance(study.get("model_test"), dict) else {}
    pt = study.get("perturbation_test") if isinstance(study.get("perturbation_test"), dict) else {}
    why: list[str] = []

    def check(name: str, result: dict | None, planned: Any) -> dict | None:
        if result is None:
            return None
        wrong = [f"seed {result.get('seed')}, not the best seed {best}"] if result.get("seed") != best else []
        if result.get("deterministic", True) is not True:
            wrong.append("stochastic task actions")
        if planned is not None and result.get("runs") != planned:
            wrong.append(f"{result.get('runs')} runs, not the study's {planned}")
        if mt.get("test_seed") is not None and result.get("test_seed", mt["test_seed"]) != mt["test_seed"]:
            wrong.append(f"test seed {result.get('test_seed')}, not the study's {mt['test_seed']}")
        if name == "evaluate.json" and result.get("env"):
            wrong.append(f"env {', '.join(result['env'])}")
        if wrong:
            why.append(f"{name} is not the study's model test ({'; '.join(wrong)}): `bresa study` runs it again")
        return None if wrong else result

    tested = check("evaluate.json", evaluate, mt.get("episodes"))
    pushed = check("perturbation.json", perturbation, pt.get("episodes", mt.get("episodes")))
    return tested, pushed, tuple(why)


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
