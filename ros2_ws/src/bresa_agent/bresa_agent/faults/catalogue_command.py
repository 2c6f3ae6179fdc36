"""``bresa faults [--quick] [--json]``: run the fault catalogue against the real components, a row per fault.

Each row says what was done, how often, what was expected, what happened and whether it passed
(``docs/faults.md`` says what each row does and how to read it). ``--quick`` runs a few trials of each fault
(``make test`` runs it), the default the full counts; ``--out DIR`` also writes the table as ``faults.md``
and ``faults.json`` there (``make faults``: ``results/faults/``). Exit 1 where a fault failed, 2 for bad
input. The graph's processes run on DDS domain ``--domain`` (loopback only); the scratch files go to a
temporary directory, kept with ``--keep``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Sequence

from bresa_agent.cli import strip_ros_args

DEFAULT_DOMAIN = 91
"""The catalogue's DDS domain: one that none of the project's tests uses."""


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="bresa faults", description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="a few trials of each fault (minutes), not the full counts")
    p.add_argument("--json", action="store_true", help="print the rows as JSON instead of the table")
    p.add_argument("--out", type=Path, default=None, help="also write faults.md and faults.json into this directory")
    p.add_argument(
        "--only", nargs="+", default=[], metavar="WORD", help="only the faults whose name or family has WORD"
    )
    p.add_argument("--list", action="store_true", help="list the faults and exit")
    p.add_argument("--seed", type=int, default=0, help="seed of the random moments and places (default 0)")
    p.add_argument("--domain", type=int, default=DEFAULT_DOMAIN, help=f"DDS domain (default {DEFAULT_DOMAIN})")
    p.add_argument("--keep", action="store_true", help="keep the scratch directory (its path is printed)")
    return p


def _cell(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def markdown(rows: Sequence, meta: dict) -> str:
    """The table of ``rows`` (``faults.Row``) under a line saying how and where it ran."""
    lines = [
        f"{'quick' if meta['quick'] else 'full'} catalogue, seed {meta['seed']}, on {meta['host']} "
        f"({meta['cores']} cores), {meta['wall_s']:.0f} s, code {meta['code']}: "
        f"{sum(r.passed for r in rows)} of {len(rows)} passed",
        "",
        "| fault | what was done | trials | expected | what happened | result |",
        "|---|---|---|---|---|---|",
    ]
    lines += [
        f"| {_cell(r.fault)} | {_cell(r.done)} | {r.trials} | {_cell(r.expected)} | {_cell(r.happened)} | "
        f"{'pass' if r.passed else '**FAIL**'} ({r.seconds:.0f} s) |"
        for r in rows
    ]
    return "\n".join(lines) + "\n"


def _code() -> str:
    """The code that ran: ``git describe --always --dirty`` where this is a checkout."""
    try:
        here = Path(__file__).resolve().parent
        done = subprocess.run(
            ["git", "-C", str(here), "describe", "--always", "--dirty"], capture_output=True, text=True, timeout=10
        )
        return done.stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def _write(out: Path, rows: Sequence, meta: dict) -> None:
    from bresa_agent import atomic

    atomic.write_text(out / "faults.md", "# Fault catalogue (`bresa faults`)\n\n" + markdown(rows, meta))
    atomic.write_json(out / "faults.json", {**meta, "rows": [r.to_dict() for r in rows]})


def main(argv: Sequence[str] | None = None) -> int:
    from bresa_agent import worker_sigint
    from bresa_agent.config import ConfigError
    from bresa_agent.faults import Context, catalogue, run_catalogue
    from bresa_agent.out_dir import check_out_dir

    args = parser().parse_args(strip_ros_args(sys.argv[1:] if argv is None else argv))
    if args.list:
        for fault in catalogue():
            print(f"{fault.family:8} {fault.name}")
        return 0
    if not 0 <= args.domain <= 232:
        print(f"bresa faults: error: --domain must be in [0, 232], got {args.domain}", file=sys.stderr)
        return 2
    if args.only and not any(any(o in f.family or o in f.name for o in args.only) for f in catalogue()):
        print(f"bresa faults: error: no fault matches {args.only} (bresa faults --list)", file=sys.stderr)
        return 2
    try:
        if args.out is not None:
            check_out_dir(args.out)
    except ConfigError as exc:
        print(f"bresa faults: error: {exc}", file=sys.stderr)
        return 2
    worker_sigint.command_takes_ctrl_c()
    work = Path(tempfile.mkdtemp(prefix="bresa-faults-"))
    ctx = Context(work, quick=args.quick, seed=args.seed, domain=str(args.domain))
    t0 = time.monotonic()

    def said(row) -> None:
        print(f"{'pass' if row.passed else 'FAIL'}  {row.fault} ({row.seconds:.0f} s): {row.happened}", file=sys.stderr)

    try:
        rows = run_catalogue(ctx, args.only, on_row=said)
    finally:
        if args.keep:
            print(f"bresa faults: scratch files kept in {work}", file=sys.stderr)
        else:
            shutil.rmtree(work, ignore_errors=True)
    meta = {
        "quick": args.quick,
        "seed": args.seed,
        "host": platform.node(),
        "cores": os.cpu_count(),
        "wall_s": round(time.monotonic() - t0, 1),
        "code": _code(),
    }
    if args.out is not None:
        _write(args.out, rows, meta)
    if args.json:
        print(json.dumps({**meta, "rows": [r.to_dict() for r in rows]}, indent=1))
    else:
        print(markdown(rows, meta), end="")
    return 0 if all(r.passed for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
