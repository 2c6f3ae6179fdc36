"""What the machine gave a benchmark's timed window: the hypervisor's steal and the busy cores.

On a VM the hypervisor runs other work on this guest's cores and counts the time it took as ``steal``
in ``/proc/stat``; it varies from run to run, and the same benchmark of the same code moves with it.
The benchmarks print it beside their
figures, so that runs compare: a figure measured under steal did not have whole cores.
``host_busy_cores`` counts every process's CPU time in the window, the benchmark's own included (a
one-thread benchmark alone on the machine shows about 1.0; with a training on the other core, 2.0).
"""

from __future__ import annotations

from pathlib import Path

PROC_STAT = Path("/proc/stat")
_STEAL, _IDLE, _IOWAIT = 7, 3, 4
"""Field indices on the ``cpu`` line: user nice system idle iowait irq softirq steal (guest time is
inside user and nice, so it is not counted again)."""


def parse_cpu_line(text: str) -> tuple[tuple[int, ...], int]:
    """The aggregate ``cpu`` line's first eight counters (USER_HZ ticks, summed over the CPUs) and the
    number of CPUs (``cpuN`` lines) of a ``/proc/stat`` text."""
    lines = text.splitlines()
    head = next((line.split() for line in lines if line.startswith("cpu ")), None)
    if head is None or len(head) < 9:
        raise ValueError("no aggregate 'cpu' line with eight counters in /proc/stat")
    cpus = sum(1 for line in lines if line.startswith("cpu") and line[3:4].isdigit())
    return tuple(int(v) for v in head[1:9]), max(cpus, 1)


class HostLoad:
    """``start()`` and ``stop()`` around a timed window; ``stop()`` returns ``host_steal_share`` (the share
    of all CPUs' time the hypervisor took) and ``host_busy_cores`` (CPU time of every process, in cores),
    or an empty dict where ``/proc/stat`` cannot be read (not Linux)."""

    def __init__(self, stat: Path = PROC_STAT):
        self.stat = stat
        self._start: tuple[int, ...] | None = None

    def _read(self) -> tuple[tuple[int, ...], int] | None:
        try:
            return parse_cpu_line(self.stat.read_text())
        except (OSError, ValueError):
            return None

    def start(self) -> "HostLoad":
        read = self._read()
        self._start = read[0] if read else None
        return self

    def stop(self) -> dict[str, float]:
        read = self._read()
        if read is None or self._start is None:
            return {}
        (now, cpus), before = read, self._start
        delta = [b - a for a, b in zip(before, now)]
        total = sum(delta)
        if total <= 0:
            return {}
        steal = delta[_STEAL]
        busy = total - delta[_IDLE] - delta[_IOWAIT] - steal
        return {"host_steal_share": steal / total, "host_busy_cores": cpus * busy / total}


def describe(load: dict[str, float]) -> str:
    """``"hypervisor steal 0.3%, 1.02 cores busy"`` for the printed tables ('' when not measured)."""
    if not load:
        return ""
    return f"hypervisor steal {100 * load['host_steal_share']:.1f}%, {load['host_busy_cores']:.2f} cores busy"
