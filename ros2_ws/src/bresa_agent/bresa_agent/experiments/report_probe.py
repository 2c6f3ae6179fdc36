"""The arena probe's table in docs/nav_results.md (issue 35, step 1), generated from the committed
``bresa sim probe-arena --json`` outputs (``probe_table``)::

    python -m bresa_agent.experiments.report_probe results/nav_arena_probe docs/nav_results.md [--check]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any, Sequence

from bresa_agent import atomic
from bresa_agent.experiments.report_tables import markdown_table

PROBE_BEGIN = "<!-- BEGIN probe table: python -m bresa_agent.experiments.report_probe results/nav_arena_probe docs/nav_results.md -->"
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
        prog="python -m bresa_agent.experiments.report_probe", description="rewrite the arena probe's table of a doc"
    )
    p.add_argument("folder", type=Path, help="the probe outputs (results/nav_arena_probe)")
    p.add_argument("doc", type=Path, help="the doc with the table's markers (docs/nav_results.md)")
    p.add_argument("--check", action="store_true", help="exit 1 where the doc's table differs; write nothing")
    args = p.parse_args(argv)
    try:
        differs = update_probe_table(args.doc, args.folder, args.check)
    except (OSError, ValueError) as exc:
        print(f"report_probe: error: {exc}", file=sys.stderr)
        return 2
    verb = ("differs" if args.check else "rewritten") if differs else "up to date"
    print(f"{args.doc}: the probe table {verb} (from {args.folder})")
    return 1 if differs and args.check else 0


if __name__ == "__main__":
    sys.exit(main())
