"""The one atomic writer (``bresa_msgs_py.atomic_write``) on a really full and a really read-only file
system: a small tmpfs mounted for the test (root only: ``chmod`` does not stop root, a read-only mount does)."""

import errno
import json
import os
import subprocess
from contextlib import contextmanager
from pathlib import Path

import pytest

from bresa_msgs_py.atomic_write import WriteFailed, write_atomic
from bresa_msgs_py.stats import write_stats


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


def fill(directory: Path) -> None:
    """Write a file in ``directory`` until its file system is full."""
    with open(directory / "filler", "wb", buffering=0) as f:
        try:
            while True:
                f.write(b"\0" * 4096)
        except OSError as exc:
            assert exc.errno == errno.ENOSPC


def test_a_full_disk_is_one_error_naming_the_file_and_the_previous_file_stays(tmp_path):
    with tmpfs(tmp_path / "disk", "1m") as disk:
        stats = disk / "stats.json"
        write_stats(str(stats), {"ticks": 3})
        fill(disk)
        with pytest.raises(WriteFailed) as caught:
            write_stats(str(stats), {"ticks": list(range(100_000))})
        assert str(caught.value) == f"cannot write {stats}: no space left on device"
        assert caught.value.errno == errno.ENOSPC
        assert json.loads(stats.read_text()) == {"ticks": 3}
        assert sorted(p.name for p in disk.iterdir()) == ["filler", "stats.json"]  # no temporary file left


def test_an_error_that_a_cpp_writer_hides_is_the_disk_full_one(tmp_path):
    """``torch.save`` into a full disk (a checkpoint): whatever torch's C++ writer makes of the write's
    OSError (a RuntimeError "[enforce fail at inline_container.cc] unexpected pos" from a buffered file),
    the writer raises that OSError's WriteFailed, and the checkpoint before stays loadable."""
    import torch

    with tmpfs(tmp_path / "disk", "1m") as disk:
        path = disk / "checkpoint.pt"
        write_atomic(path, lambda f: torch.save({"x": torch.zeros(10)}, f), "wb")
        fill(disk)
        with pytest.raises(WriteFailed, match=f"cannot write {path}: no space left on device"):
            write_atomic(path, lambda f: torch.save({"x": torch.zeros(1_000_000)}, f), "wb")
        assert torch.equal(torch.load(path)["x"], torch.zeros(10))
        assert sorted(p.name for p in disk.iterdir()) == ["checkpoint.pt", "filler"]


def test_a_read_only_file_system_is_one_error_naming_the_file(tmp_path):
    with tmpfs(tmp_path / "disk", "1m") as disk:
        (disk / "old.txt").write_text("before")
        subprocess.run(["mount", "-o", "remount,ro", str(disk)], check=True)
        with pytest.raises(WriteFailed) as caught:
            write_atomic(disk / "old.txt", lambda f: f.write("after"))
        assert str(caught.value) == f"cannot write {disk / 'old.txt'}: read-only file system"
        assert (disk / "old.txt").read_text() == "before"


def test_write_failed_crosses_a_process_boundary_whole():
    """A worker's WriteFailed reaches the command pickled (a pool's result): the same type and message."""
    import pickle

    exc = WriteFailed(errno.ENOSPC, "cannot write x: no space left on device")
    again = pickle.loads(pickle.dumps(exc))
    assert type(again) is WriteFailed and str(again) == str(exc) and again.errno == errno.ENOSPC
