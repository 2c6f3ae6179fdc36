"""``bresa report DIR``: ``DIR/report.md`` and ``DIR/figures/*.png`` from a study (or from `bresa train` runs).

The figures of the paper's evaluation: successes, violations and their ratio per method for each setting
(Fig. 5), the success-violation ratio over the settings of a parameter study (Fig. 6), cumulative
learning curves with their spread over seeds (Fig. 8), the model test (Table I) where the study ran one,
our numbers beside the paper's, with Bresa's improvement over the baseline per setting, and where the
training time went (the updates' matrix products at this machine's peak rate against the wall time). Each
figure over the seeds comes with its bootstrap 95% interval and interquartile mean (``seed_stats``), and each
comparison of Bresa with the baseline says whether their intervals overlap; ``--json`` prints those
statistics as one JSON object.

This module is the command and the top-level write; the report's parts live beside it, each importing only
those before it: ``paper_numbers`` (the paper's figures), ``report_groups`` (finding the runs, their
statistics), ``report_tables`` (Markdown tables, Table I), ``report_figures`` (Fig. 6 and 8),
``report_compute`` (where the training time went), ``report_control`` (a study's settings against its
control, and ``docs/maze_results.md``'s generated block: ``--hypotheses``), ``report_sections``
(``report.md``'s sections) and ``readme_block`` (the README's generated block).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any, Sequence

from bresa_agent import atomic
from bresa_agent.experiments import seed_stats
from bresa_agent.experiments.readme_block import README_BEGIN, README_END, update_readme, update_readme_figure
from bresa_agent.experiments.report_control import HYPOTHESES_BEGIN, HYPOTHESES_END, update_doc
from bresa_agent.experiments.report_groups import STAT_FIGURES, Group, comparison_rows, discover
from bresa_agent.experiments.report_sections import report_lines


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
    out = root / "report.md"
    atomic.write_text(out, "\n".join(report_lines(root, groups, study, figures)))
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
        f"{README_BEGIN} and {README_END}, and its figure (results/demo/comparison.png), from the "
        "results/ folder beside it",
    )
    p.add_argument(
        "--hypotheses",
        type=Path,
        nargs="?",
        const=Path("docs/maze_results.md"),
        default=None,
        metavar="DOC",
        help="rewrite the hypothesis tests' figures in DOC (default docs/maze_results.md) between its lines "
        f"{HYPOTHESES_BEGIN} and {HYPOTHESES_END}, from results/maze_hypotheses and "
        "results/maze_hypotheses_probe beside its folder",
    )
    p.add_argument(
        "--json",
        action="store_true",
        help="print the statistics over the seeds (per setting and method: mean, std, IQM, bootstrap 95%% "
        "interval; per comparison: whether the intervals overlap) as one JSON object; DIR/report.md is "
        "written as without it",
    )
    args = p.parse_args(argv)
    if args.dir is None and args.readme is None and args.hypotheses is None:
        p.error("give a directory to report, or --readme, or --hypotheses")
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
            figure = update_readme_figure(args.readme.parent / "results")
            say(f"{args.readme}: its figure {figure}" if figure else f"{args.readme}: no demo results for its figure")
        if args.hypotheses is not None:
            changed = update_doc(args.hypotheses)
            say(f"{args.hypotheses}: the hypothesis tests' figures {'rewritten' if changed else 'up to date'}")
    except (FileNotFoundError, ValueError) as exc:
        print(f"bresa report: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
