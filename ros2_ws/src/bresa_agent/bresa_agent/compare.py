"""``bresa compare DIR_A DIR_B ...``: a table of the runs' successes and violations and the bar chart
of successes, violations and their ratio per method (paper Fig. 5a)."""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Sequence

from bresa_agent.results import ratio, read_summary


def table(summaries: Sequence[dict]) -> str:
    head = f"{'method':<10} {'task':<5} {'seeds':>5} {'episodes':>8} {'successes':>10} {'violations':>10} {'ratio':>7}"
    lines = [head, "-" * len(head)]
    for s in summaries:
        lines.append(f"{s['method']:<10} {s['task']:<5} {len(s['runs']):>5} {s['episodes']:>8} "
                     f"{s['mean_successes']:>10.2f} {s['mean_violations']:>10.2f} "
                     f"{ratio(s['mean_successes'], s['mean_violations']):>7.2f}")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="bresa compare", description=__doc__.splitlines()[0])
    p.add_argument("runs", type=Path, nargs="+", help="run directories of `bresa train`")
    p.add_argument("--out", type=Path, default=None, help="bar chart PNG (default: comparison.png beside the runs)")
    args = p.parse_args(argv)
    try:
        summaries = [read_summary(d) for d in args.runs]
    except (FileNotFoundError, ValueError) as exc:
        print(f"bresa compare: error: {exc}", file=sys.stderr)
        return 2
    print(table(summaries))
    from bresa_agent.plots import plot_comparison

    out = args.out or Path(os.path.commonpath([str(d.resolve()) for d in args.runs])) / "comparison.png"
    if out.is_dir():
        out = out / "comparison.png"
    print(f"bar chart: {plot_comparison(summaries, out)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
