"""A full disk at each kind of write of ``bresa train``: the checkpoint, ``episodes.csv``, ``summary.json``,
the offline cache and the plots. Each must end the command with a one-line error naming the file and "no
space left on device" (exit 1, no traceback), the files written before it whole and loadable, and no
temporary file left behind.

How the disk is made full: a small tmpfs (``DISK_MIB``), really filled, as ``test_disk_faults`` does it.
Mounting one needs root, or a user namespace: each fault runs in a private mount namespace of its own
(``unshare -m``; ``unshare -r -m`` as a user, where the kernel allows user namespaces), so that the tmpfs
is nobody else's and goes away with the fault, however it ends. The command runs on the empty tmpfs (its
start-up check of free space passes), and the disk is filled while it runs, at the moment that makes the
next write the one of the row's kind: after the first checkpoint, leaving 64 KiB (room for every small
file, none for a checkpoint); mid-run with no checkpoint due (``checkpoint_every`` above the run), leaving
nothing (the next write is ``episodes.csv``); with the command stopped (SIGSTOP) once its seed has written
its last checkpoint, then continued (the next write is the command's ``summary.json``); once the run
directory exists, with the offline cache on the tmpfs (``--offline-dir``: the seed's first write there);
and once ``summary.json`` is there (the plots come next)."""

from __future__ import annotations

import errno
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

from bresa_agent.faults import Context, Fault, Row
from bresa_agent.faults.procs import Started, csv_rows, no_traceback, train_nav, wait_for

DISK_MIB = 24
"""The tmpfs: above the 16 MiB a run needs free at its start (``out_dir.MIN_FREE_BYTES``)."""
SMALL_FILES = 64 * 1024
"""What the checkpoint fault leaves free: every CSV, JSON and TensorBoard write fits, a checkpoint does not."""
RUN_TIMEOUT_S = 240.0


def fill(directory: Path, leave: int = 0) -> int:
    """Fill the file system of ``directory`` with a file, then give ``leave`` bytes of it back; its size."""
    chunk = b"\0" * 2**20
    with open(directory / "filler", "wb", buffering=0) as f:
        for size in (2**20, 4096):
            try:
                while True:
                    f.write(chunk[:size])
            except OSError as exc:
                if exc.errno != errno.ENOSPC:
                    raise
        end = f.tell()
        os.ftruncate(f.fileno(), max(end - leave, 0))
    return end - leave


def _checkpoint_loads(path: Path) -> int:
    """Rows of a loadable checkpoint (ValueError naming it where it does not load)."""
    from bresa_agent.training.seed_run import load_checkpoint

    return len(load_checkpoint(path)["rows"])


def _scenario(kind: str, disk: Path, aside: Path, domain: str) -> tuple[Started, Path, str]:
    """Start the command, fill the disk at the kind's moment; (the process, the run directory, the file the
    error must name)."""
    run = disk / "run"
    seed = run / "seed_0"
    if kind == "checkpoint":
        proc = Started(train_nav(run, 400, "--set", "checkpoint_every=1"), aside / "train.log", domain)
        wait_for(lambda: (seed / "checkpoint.pt").is_file(), RUN_TIMEOUT_S, "the first checkpoint", [proc])
        fill(disk, SMALL_FILES)
        return proc, run, "checkpoint.pt"
    if kind == "episodes.csv":
        proc = Started(train_nav(run, 400, "--set", "checkpoint_every=1000"), aside / "train.log", domain)
        wait_for(lambda: csv_rows(seed / "episodes.csv") >= 2, RUN_TIMEOUT_S, "two episodes", [proc])
        fill(disk)
        return proc, run, "episodes.csv"
    if kind == "summary.json":
        proc = Started(train_nav(run, 3, "--set", "checkpoint_every=1"), aside / "train.log", domain)
        wait_for(lambda: csv_rows(seed / "episodes.csv") >= 1, RUN_TIMEOUT_S, "the first episode", [proc])
        proc.signal(signal.SIGSTOP)  # the command; its seed's worker trains on
        try:
            wait_for(lambda: _last_checkpoint(seed / "checkpoint.pt", 3), RUN_TIMEOUT_S, "the seed's last checkpoint")
            time.sleep(2.0)  # its TensorBoard events closed
            fill(disk)
        finally:
            proc.signal(signal.SIGCONT)
        return proc, run, "summary.json"
    if kind == "offline cache":
        out = aside / "run"
        cache = disk / "cache"
        proc = Started(
            train_nav(out, 2, "--set", "offline.seed=0", "--offline-dir", str(cache)), aside / "train.log", domain
        )
        wait_for(lambda: (out / "config.yaml").is_file(), RUN_TIMEOUT_S, "the run directory", [proc])
        fill(disk)
        return proc, cache, ".npz"
    if kind == "plots":
        proc = Started(train_nav(run, 2, plots=True), aside / "train.log", domain)
        wait_for(lambda: (run / "summary.json").is_file(), RUN_TIMEOUT_S, "summary.json", [proc])
        fill(disk)
        return proc, run, ".png"
    raise ValueError(f"unknown kind of write {kind!r}")


def _last_checkpoint(path: Path, episodes: int) -> bool:
    try:
        return _checkpoint_loads(path) == episodes
    except (ValueError, OSError):
        return False


def _intact(kind: str, disk: Path, run: Path) -> list[str]:
    """What is wrong with the files written before the disk filled (nothing: [])."""
    problems = [f"{p.name} left behind" for p in disk.rglob("*.tmp")]
    seed = run / "seed_0"
    if kind in ("checkpoint", "summary.json"):
        try:
            kept = _checkpoint_loads(seed / "checkpoint.pt")
        except (ValueError, OSError) as exc:
            return [*problems, f"the last checkpoint: {exc}"]
        rows = csv_rows(seed / "episodes.csv")
        if not 1 <= kept <= rows <= kept + 1:
            problems.append(f"checkpoint of {kept} episodes, episodes.csv of {rows}")
    elif kind == "episodes.csv" and csv_rows(seed / "episodes.csv") < 2:
        problems.append("episodes.csv lost its rows")
    elif kind == "offline cache" and list(run.glob("*.npz")):
        problems.append("a cache file was left (it would be loaded as whole)")
    elif kind == "plots":
        summary = json.loads((run / "summary.json").read_text())
        if len(summary.get("runs", [])) != 1:
            problems.append("summary.json lost its run")
    return problems


def in_namespace(kind: str, where: Path, domain: str) -> Row:
    """The fault, in this (private) mount namespace: mount the tmpfs, run, judge."""
    disk = where / "disk"
    disk.mkdir(parents=True)
    mounted = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", f"size={DISK_MIB}m", "tmpfs", str(disk)], capture_output=True, text=True
    )
    if mounted.returncode != 0:
        raise RuntimeError(f"cannot mount a tmpfs: {mounted.stderr.strip()}")
    proc, run, names = _scenario(kind, disk, where, domain)
    try:
        code = proc.wait(RUN_TIMEOUT_S)
    finally:
        proc.kill_group()
    err = proc.text()
    lines = [line for line in err.splitlines() if "no space left on device" in line]
    problems = [
        *([] if code == 1 else [f"exit {code}"]),
        *([] if no_traceback(err) else ["a traceback"]),
        *([] if any(names in line for line in lines) else [f"no line names the {kind} file"]),
        *[f"{line!r} names no file on the disk" for line in lines if f"cannot write {disk}/" not in line],
        *_intact(kind, disk, run),
    ]
    named = next((line for line in reversed(lines) if names in line), lines[-1] if lines else "(none)")
    return Row(
        "",
        f"`bresa train` on a {DISK_MIB} MiB tmpfs, filled up to the {kind} write",
        1,
        'exit 1; each error one line naming the file and "no space left on device"; no traceback; the files '
        "before it whole and loadable; no temporary file left",
        f"exit {code}; {named.strip()[:160]}" + (f"; {'; '.join(problems)}" if problems else ""),
        not problems,
    )


def _namespace_command() -> list[str]:
    """A private mount namespace: root's own, a user's in a user namespace of its own."""
    unshare = shutil.which("unshare")
    if unshare is None:
        raise RuntimeError("unshare (util-linux) is not installed: no private tmpfs can be mounted")
    return [unshare, "-m", "--propagation", "private"] if os.geteuid() == 0 else [unshare, "-r", "-m"]


def disk_full(kind: str):
    def fault(ctx: Context) -> Row:
        where = ctx.scratch(f"disk_{kind.replace(' ', '_').replace('.', '_')}")
        cmd = [*_namespace_command(), sys.executable, "-m", "bresa_agent.faults.disk", kind, str(where), ctx.domain]
        done = subprocess.run(cmd, capture_output=True, text=True, timeout=2 * RUN_TIMEOUT_S + 60)
        try:
            return Row(**json.loads(done.stdout.strip().splitlines()[-1]))
        except (IndexError, ValueError, TypeError):
            raise RuntimeError(f"the fault's namespace exited {done.returncode}: {done.stderr.strip()[-300:]!r}")

    return fault


KINDS = ("checkpoint", "episodes.csv", "summary.json", "offline cache", "plots")
FAULTS = [Fault(f"full disk at the {kind} write", disk_full(kind), "disk") for kind in KINDS]


def main(argv: list[str]) -> int:
    kind, where, domain = argv
    from bresa_agent.faults import run_fault

    row = run_fault(Fault(kind, lambda ctx: in_namespace(kind, Path(where), domain), "disk"), None)
    print(json.dumps(row.to_dict()))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
