"""``bresa compare DIR_A DIR_B ...``: a table of the runs' successes and violations and the bar chart
of successes, violations and their ratio per method (paper Fig. 5a)."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Sequence

from bresa_agent.training.run_records import ratio, read_summary


def table(summaries: Sequence[dict]) -> str:
    head = f"{'method':<10} {'task':<5} {'seeds':>5} {'episodes':>8} {'successes':>10} {'violations':>10} {'ratio':>7}"
    lines = [head, "-" * len(head)]
    for s in summaries:
        lines.append(
            f"{s['method']:<10} {s['task']:<5} {len(s['runs']):>5} {s['episodes']:>8} "
            f"{s['mean_successes']:>10.2f} {s['mean_violations']:>10.2f} "
            f"{ratio(s['mean_successes'], s['mean_violations']):>7.2f}"
        )
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="bresa compare", description=__doc__.splitlines()[0])
    p.add_argument("runs", type=Path, nargs="+", help="run directories of `bresa train`")
    p.add_argument("--out", type=Path, default=None, help="bar chart PNG (default: comparison.png beside the runs)")
    args = p.parse_args(argv)
    try:
        summaries = [read_summary(d) for d in args.runs]
        for d, s in zip(args.runs, summaries):
            if "mean_successes" not in s or "mean_violations" not in s:
                raise ValueError(
                    f"{d / 'summary.json'}: not a `bresa train` summary (no mean_successes, mean_violations)"
                )
        tasks = {s["task"] for s in summaries}
        if len(tasks) > 1:
            raise ValueError(
                "the runs are of different tasks: "
                + ", ".join(f"{d} {s['task']}" for d, s in zip(args.runs, summaries))
            )
        out = chart_path(args.runs, args.out)
    except (FileNotFoundError, ValueError) as exc:
        print(f"bresa compare: error: {exc}", file=sys.stderr)
        return 2
    if len({s["episodes"] for s in summaries}) > 1:
        print(
            "bresa compare: warning: the runs trained for different numbers of episodes ("
            + ", ".join(f"{d} {s['episodes']}" for d, s in zip(args.runs, summaries))
            + "): their successes and violations are not like for like",
            file=sys.stderr,
        )
    print(table(summaries))
    from bresa_agent.training.plots import plot_comparison

    print(f"bar chart: {plot_comparison(summaries, out)}")
    return 0


def chart_path(runs: Sequence[Path], given: Path | None) -> Path:
    """Where the bar chart goes: ``given`` (a file of a format matplotlib writes, or a directory), else
    ``comparison.png`` in the runs' common directory (the current one when that is the file system's root)."""
    from matplotlib.backend_bases import FigureCanvasBase

    if given is None:
        common = Path(os.path.commonpath([str(d.resolve()) for d in runs]))
        given = (Path.cwd() if common == Path(common.anchor) else common) / "comparison.png"
    if given.is_dir():
        given = given / "comparison.png"
    kinds = set(FigureCanvasBase.get_supported_filetypes()) - {"pgf"}  # (pgf needs a LaTeX installation)
    if given.suffix.lstrip(".").lower() not in kinds:
        raise ValueError(
            f"--out {given}: not a chart file name (it must end in one of: {', '.join('.' + k for k in sorted(kinds))})"
        )
    return given


if __name__ == "__main__":
    sys.exit(main())
