"""``bresa faults``: a catalogue of faults, each run against the real components, one row each.

Every fault is a small function ``fault(ctx) -> Row``: it does the harm (a signal at a seeded moment, a full
disk, a damaged file, hostile messages, a node killed, a clock that jumps), through the same commands and
nodes a user runs (subprocesses of ``bresa train``, ``study``, ``evaluate``, the node graph's executables,
on tiny configs), and says what was done, how often, what was expected, what happened and whether that
passed. ``CATALOGUE`` lists them in the order of the table; ``run_catalogue`` runs them. The families live
in their own modules: ``kills`` (SIGKILL and SIGINT, then a resume), ``disk`` (a full disk at each kind of
write), ``damage`` (truncated and corrupted files), ``graph_faults`` (hostile messages, damaged critic
updates, clock jumps in real time), ``graph_kills`` (the graph's nodes killed, clock jumps in lockstep). ``docs/faults.md`` says what each row does and how to read it.
"""

from __future__ import annotations

import dataclasses
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence


@dataclass
class Row:
    """One fault's line of the table."""

    fault: str
    """Its name (``train: SIGKILL, then --resume``)."""
    done: str
    """What was done to the component."""
    trials: int
    """How often."""
    expected: str
    """What the design says must happen."""
    happened: str
    """What did (the figures)."""
    passed: bool
    seconds: float = 0.0
    """Wall time of the fault's trials."""

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


@dataclass
class Context:
    """What every fault gets: its scratch directory, the trial counts, the seed of the random moments, the
    DDS domain of the graph's processes, and a cache of what several faults share (a trained run, a graph)."""

    work: Path
    quick: bool
    seed: int = 0
    domain: str = "91"
    shared: dict[str, Any] = field(default_factory=dict)

    def trials(self, quick: int, full: int) -> int:
        return quick if self.quick else full

    def scratch(self, name: str) -> Path:
        """A fresh directory of the work directory for one fault."""
        path = self.work / name
        path.mkdir(parents=True, exist_ok=False)
        return path

    def once(self, key: str, make: Callable[[], Any]) -> Any:
        """``make()``'s value, made once per catalogue run (an exception is kept and raised again)."""
        if key not in self.shared:
            try:
                self.shared[key] = make()
            except Exception as exc:  # every fault that needs it fails with the same reason
                self.shared[key] = exc
        value = self.shared[key]
        if isinstance(value, Exception):
            raise value
        return value


@dataclass(frozen=True)
class Fault:
    """A catalogue entry: its name and the function that runs it."""

    name: str
    run: Callable[[Context], Row]
    family: str


def _catalogue() -> list[Fault]:
    from bresa_agent.faults import damage, disk, graph_faults, graph_kills, kills

    return [*kills.FAULTS, *disk.FAULTS, *damage.FAULTS, *graph_faults.FAULTS, *graph_kills.FAULTS]


def catalogue() -> list[Fault]:
    """Every fault, in the order of the table."""
    return _catalogue()


def run_fault(fault: Fault, ctx: Context) -> Row:
    """``fault`` run once: its row, or a failed row saying where the fault itself broke off."""
    t0 = time.monotonic()
    try:
        row = fault.run(ctx)
    except Exception as exc:  # a fault that could not be run is a failed row, not a stopped catalogue
        last = traceback.extract_tb(exc.__traceback__)[-1]
        row = Row(
            fault.name,
            "(did not complete)",
            0,
            "",
            f"{type(exc).__name__}: {exc} (at {Path(last.filename).name}:{last.lineno})",
            False,
        )
    row.fault = fault.name
    row.seconds = round(time.monotonic() - t0, 1)
    return row


def run_catalogue(ctx: Context, only: Sequence[str] = (), on_row: Callable[[Row], None] | None = None) -> list[Row]:
    """Run the faults whose family or name contains one of ``only`` (all where empty); ``on_row(row)``
    after each."""
    rows = []
    for fault in catalogue():
        if only and not any(o in fault.family or o in fault.name for o in only):
            continue
        row = run_fault(fault, ctx)
        rows.append(row)
        if on_row is not None:
            on_row(row)
    return rows
