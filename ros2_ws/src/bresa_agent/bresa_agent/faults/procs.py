"""The faults' processes: the ``bresa`` commands and the graph's executables as a user starts them, each
in a session of its own (its workers in its process group), its output in a log file, on the catalogue's
DDS domain and on loopback."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

BIN = Path(sys.executable).parent
SMALL_NAV = (
    "offline.n_tuples=600",
    "agent.pretrain_steps=20",
    "agent.batch_size=32",
    "agent.hidden=[32, 32]",
    "agent.learning_starts=16",
    "agent.buffer_size=20000",
    "env.horizon=30",
    "agent.eps_safe=0.95",
)
"""A nav run of seconds (the real components, smaller sizes; the tests' SMALL with a threshold that lets the
agent move, so that the episodes differ)."""


def bresa(*args: str) -> list[str]:
    """``bresa ARGS`` as this interpreter runs it (no console script needed)."""
    return [sys.executable, "-m", "bresa_agent.cli", *args]


def sets(values: Sequence[str]) -> list[str]:
    return [a for v in values for a in ("--set", v)]


def train_args(
    out: Path, episodes: int, *extra: str, seeds: Sequence[str] = ("0",), plots: bool = False, overrides=SMALL_NAV
) -> list[str]:
    """``bresa train``'s arguments for a small Bresa nav run into ``out``: ``extra`` arguments, then
    ``overrides`` as ``--set``s (later ones win)."""
    return [
        "train",
        "--task",
        "nav",
        "--method",
        "bresa",
        "--seeds",
        *seeds,
        "--episodes",
        str(episodes),
        "--out",
        str(out),
        *([] if plots else ["--no-plots"]),
        *extra,
        *sets(overrides),
    ]


def train_nav(out: Path, episodes: int, *extra: str, plots: bool = False) -> list[str]:
    """``bresa train`` of one small nav seed (``SMALL_NAV``) into ``out``, ``extra`` arguments added: the run
    the catalogue's kill and full-disk faults act on."""
    return bresa(*train_args(out, episodes, *extra, plots=plots))


def environment(domain: str) -> dict[str, str]:
    """This process's environment with the catalogue's DDS domain, discovery on this machine only."""
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(domain), PYTHONUNBUFFERED="1")
    env.pop("ROS_STATIC_PEERS", None)
    return env


def no_traceback(text: str) -> bool:
    """No Python traceback nor "Exception ignored" in a command's output."""
    return "Traceback" not in text and "Exception ignored" not in text


@dataclass
class Ran:
    """A finished command: its exit code (negative: the signal that ended it) and its output."""

    code: int
    err: str
    wall_s: float


def run(cmd: Sequence[str], log: Path, domain: str, timeout: float = 300.0) -> Ran:
    """``cmd`` to its end (its stdout and stderr into ``log``); killed with its group after ``timeout``."""
    proc = Started(cmd, log, domain, stdout_too=True)
    try:
        code = proc.wait(timeout)
    finally:
        proc.kill_group()
    return Ran(code, log.read_text(errors="replace"), proc.wall_s())


class Started:
    """A command running in a session of its own, its stdout and stderr into ``log``."""

    def __init__(self, cmd: Sequence[str], log: Path, domain: str, stdout_too: bool = False) -> None:
        self.log = log
        self._file = open(log, "w")
        self.t0 = time.monotonic()
        self.proc = subprocess.Popen(
            list(cmd),
            stdout=self._file if stdout_too else subprocess.DEVNULL,
            stderr=self._file,
            env=environment(domain),
            start_new_session=True,
        )
        self.pid = self.proc.pid
        self.ended_at: float | None = None

    def alive(self) -> bool:
        return self.proc.poll() is None

    def text(self) -> str:
        return self.log.read_text(errors="replace")

    def signal(self, sig: int, group: bool = False) -> None:
        """``sig`` to the command (or, as a terminal's Ctrl-C, to its whole process group)."""
        try:
            os.killpg(self.pid, sig) if group else os.kill(self.pid, sig)
        except ProcessLookupError:
            pass

    def wait(self, timeout: float) -> int:
        """Its exit code; TimeoutError after ``timeout`` s."""
        try:
            code = self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            raise TimeoutError(f"{Path(self.proc.args[0]).name} ... still running after {timeout:g} s") from None
        self.ended_at = self.ended_at or time.monotonic()
        self._file.close()
        return code

    def wall_s(self) -> float:
        return (self.ended_at or time.monotonic()) - self.t0

    def group_gone(self, timeout: float) -> bool:
        """Whether every process of its group (its workers) has ended within ``timeout`` s."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            try:
                os.killpg(self.pid, 0)
            except ProcessLookupError:
                return True
            time.sleep(0.05)
        return False

    def kill_group(self) -> None:
        """SIGKILL to whatever of its group is left (the end of every fault, passed or not)."""
        try:
            os.killpg(self.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        if self.proc.poll() is None:
            self.proc.wait()
        self._file.close()


def wait_for(predicate: Callable[[], bool], timeout: float, what: str, alive: Sequence[Started] = ()) -> None:
    """Poll ``predicate`` until true; TimeoutError naming ``what`` after ``timeout`` s, RuntimeError when a
    process of ``alive`` exits meanwhile (with the end of its log)."""
    deadline = time.monotonic() + timeout
    while not predicate():
        for proc in alive:
            if not proc.alive():
                raise RuntimeError(f"{what}: a process exited ({proc.proc.returncode}): {proc.text()[-300:]!r}")
        if time.monotonic() > deadline:
            raise TimeoutError(f"timed out after {timeout:g} s waiting for {what}")
        time.sleep(0.02)


def csv_rows(path: Path) -> int:
    """Data rows of a CSV file written so far (0 where there is none)."""
    try:
        with open(path, "rb") as f:
            return max(f.read().count(b"\n") - 1, 0)
    except OSError:
        return 0
