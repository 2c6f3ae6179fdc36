"""Keep this machine's cores from halting while the 1 kHz graph runs: one SCHED_IDLE spinner per core.

A core with nothing to run halts. On a VM without a cpuidle driver (the kernel's idle is a plain HLT) a
halted virtual core is a thread that the hypervisor has put to sleep, and the message or timer that
should wake a node's thread waits until the hypervisor runs the core again. The graph's processes
sleep between their 1 kHz messages, so the ticks paid for it. With the spinners the real-time period
keeps closer to 1 ms and lockstep runs faster, but the reflex latency at the agent grows (``bresa bench
graph`` with and without ``--keep-cores-awake`` prints both).

A real-time host does the same in its kernel (``idle=poll``, the idle states off in firmware, or
``/dev/cpu_dma_latency`` held at 0 where a cpuidle driver runs, as ``cyclictest`` holds it). Here the
in-guest equivalent is a busy process per core under ``SCHED_IDLE``: the scheduler runs it only when
nothing else wants the core and preempts it for any other task at once, so it takes no scheduled time
from the nodes or from training; it does keep every core at 100% (a laptop's fan and battery will say so).

The price, on a VM whose virtual cores share the host's resources: a busy core slows the other
(``bresa bench control`` runs slower beside a spinner than alone), and the hypervisor takes more time
when both cores are busy. The spinners buy on-time ticks with slower compute, which is why it is an
option and not a default.

Each spinner dies with the thread that started it (the kernel's parent-death signal), so none outlives a
killed launcher; start them from a thread that lives as long as they should (the main thread).
"""

from __future__ import annotations

import os
import subprocess
import sys

SPINNER = """
import ctypes, os, signal, sys
cpu, parent = int(sys.argv[1]), int(sys.argv[2])
try:
    ctypes.CDLL(None).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG: killed with the thread that started it
except (OSError, AttributeError):
    pass
os.sched_setaffinity(0, {cpu})
os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))
while os.getppid() == parent:
    for _ in range(200_000):
        pass
"""
"""The spinner: pinned to its core, SCHED_IDLE, killed by the kernel when the thread that started it
ends (``PR_SET_PDEATHSIG``), and in any case stopping once its parent is gone (it is re-parented): under
load a SCHED_IDLE process may not run for seconds, so the check alone could leave it waiting."""


def available() -> str | None:
    """None where spinners can run here, else why not (not Linux: no SCHED_IDLE or CPU affinity)."""
    if not hasattr(os, "SCHED_IDLE") or not hasattr(os, "sched_setaffinity"):
        return "keeping cores awake needs Linux (SCHED_IDLE and CPU affinity)"
    return None


class AwakeCores:
    """A context manager: one spinner per core this process may run on, from ``start()`` to ``stop()``.

    ``cpus`` (default: this process's affinity) chooses the cores."""

    def __init__(self, cpus: set[int] | None = None):
        self.cpus = sorted(cpus if cpus is not None else os.sched_getaffinity(0))
        self.spinners: list[subprocess.Popen] = []

    def start(self) -> "AwakeCores":
        why = available()
        if why is not None:
            raise RuntimeError(why)
        if self.spinners:
            return self
        parent = str(os.getpid())
        for cpu in self.cpus:
            self.spinners.append(
                subprocess.Popen(
                    [sys.executable, "-c", SPINNER, str(cpu), parent],
                    stdin=subprocess.DEVNULL,
                    stdout=subprocess.DEVNULL,
                    stderr=subprocess.DEVNULL,
                )
            )
        return self

    def stop(self) -> None:
        for p in self.spinners:
            p.kill()
        for p in self.spinners:
            p.wait()
        self.spinners = []

    def __enter__(self) -> "AwakeCores":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()
