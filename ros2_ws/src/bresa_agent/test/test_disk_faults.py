"""``bresa train`` on a file system that refuses its writes: a read-only one or one with too little space
is refused up front (exit 2, nothing trained), and a disk that fills during the run ends it with one line
naming the file and "no space left on device" (exit 1, no traceback), its last checkpoint whole. On a
small tmpfs mounted for the test (root only: ``chmod`` does not stop root, a read-only mount does)."""

import csv
import errno
import os
import subprocess
import sys
import time
from contextlib import contextmanager
from pathlib import Path

import pytest

from bresa_agent.cli import main as bresa
from bresa_agent.out_dir import MIN_FREE_BYTES

from agent_test_helpers import SMALL, nav_args


@contextmanager
def tmpfs(where: Path, size: str):
    """A tmpfs of ``size`` mounted at ``where`` for the block; skips where this process may not mount."""
    if os.geteuid() != 0:
        pytest.skip("mounting a small tmpfs needs root (a full or read-only file system cannot be made otherwise)")
    where.mkdir(parents=True, exist_ok=True)
    done = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(where)], capture_output=True, text=True, check=False
    )
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.strip()}")
    try:
        yield where
    finally:
        subprocess.run(["umount", "-l", str(where)], check=False)


def train_args(out, episodes):
    return nav_args(out, ("0",), episodes, overrides=[*SMALL, "checkpoint_every=1"])


def test_a_read_only_out_is_exit_2_before_any_work(tmp_path, capsys):
    with tmpfs(tmp_path / "disk", "32m") as disk:
        subprocess.run(["mount", "-o", "remount,ro", str(disk)], check=True)
        assert bresa(train_args(disk / "run", 2)) == 2
        err = capsys.readouterr().err
        assert f"--out {disk / 'run'}: cannot write in {disk} (Read-only file system)" in err, err
        assert not (disk / "run").exists()


def test_an_out_with_too_little_free_space_is_exit_2_saying_how_much(tmp_path, capsys):
    with tmpfs(tmp_path / "disk", "4m") as disk:
        assert bresa(train_args(disk / "run", 2)) == 2
        err = capsys.readouterr().err
        assert (
            f"--out {disk / 'run'}: 4.0 MiB free on the file system of {disk}, under the "
            f"{MIN_FREE_BYTES // 2**20} MiB a run needs" in err
        ), err
        assert not (disk / "run").exists()


def test_a_disk_that_fills_during_training_is_one_line_naming_the_file_and_the_checkpoint_stays(tmp_path):
    from bresa_agent.training.seed_run import load_checkpoint

    with tmpfs(tmp_path / "disk", f"{MIN_FREE_BYTES // 2**20 + 4}m") as disk:
        seed_dir = disk / "run" / "seed_0"
        with open(tmp_path / "stderr.txt", "w") as stderr:
            proc = subprocess.Popen(
                [sys.executable, "-m", "bresa_agent.cli", *train_args(disk / "run", 400)],
                stdout=subprocess.DEVNULL,
                stderr=stderr,
            )
            try:
                deadline = time.monotonic() + 240
                while not (seed_dir / "checkpoint.pt").is_file():
                    assert proc.poll() is None and time.monotonic() < deadline, (tmp_path / "stderr.txt").read_text()
                    time.sleep(0.2)
                with open(disk / "filler", "wb", buffering=0) as f:  # the disk fills while the seed trains
                    with pytest.raises(OSError) as full:
                        while True:
                            f.write(b"\0" * 4096)
                    assert full.value.errno == errno.ENOSPC
                code = proc.wait(timeout=240)
            finally:
                proc.kill()
        err = (tmp_path / "stderr.txt").read_text()
        assert code == 1, err
        assert "Traceback" not in err and "Exception ignored" not in err, err
        lines = [line for line in err.splitlines() if "no space left on device" in line]
        assert lines and all(f"cannot write {disk / 'run'}/" in line for line in lines), err
        assert lines[-1].startswith(f"bresa train: error: cannot write {disk / 'run'}/"), err
        with open(seed_dir / "episodes.csv", newline="") as f:
            rows = list(csv.DictReader(f))
        kept = load_checkpoint(seed_dir / "checkpoint.pt")["rows"]  # the last good one, whole
        assert 1 <= len(kept) <= len(rows) <= len(kept) + 1 < 400
        assert [r["episode"] for r in kept] == [int(r["episode"]) for r in rows[: len(kept)]]
        assert not list(disk.rglob("*.tmp"))  # no temporary file left of the write that failed


def test_an_out_without_write_permission_is_exit_2_before_any_work(tmp_path, capsys):
    """A directory this user may not write in (its mode 0555). Root writes there anyway, so as root the
    read-only mount above is the refusal this path takes (both come out of the same probe)."""
    if os.geteuid() == 0:
        pytest.skip("as root a directory's mode does not stop a write (the read-only mount test covers the refusal)")
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o555)
    try:
        assert bresa(train_args(locked / "run", 2)) == 2
        err = capsys.readouterr().err
        assert f"--out {locked / 'run'}: cannot write in {locked} (Permission denied)" in err, err
        assert not (locked / "run").exists()
    finally:
        locked.chmod(0o755)
