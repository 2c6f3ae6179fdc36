"""The project's one atomic file writer: a sibling temporary file, written, fsynced, then renamed over the
target, so that a reader (a resume, ``bresa bench graph``) finds the previous file or the new one whole,
never half of one. Here, below every package that writes files (``bresa_agent.atomic`` builds on it; the
nodes' timing file uses it directly), because the imports between packages run one way.

A write that fails (the disk full, a read-only file system, no permission) raises ``WriteFailed``, whose
message names the file and the reason ("cannot write runs/x/seed_0/checkpoint.pt: no space left on
device"); the temporary file is removed and the file there before stays as it was. A writer that goes
through C++ (``torch.save``) turns the ``OSError`` of its file's ``write`` into a RuntimeError ("[enforce
fail at inline_container.cc] unexpected pos"): the ``OSError`` is caught on its way and is the one raised.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Any, Callable

_UMASK = os.umask(0)
os.umask(_UMASK)


class WriteFailed(OSError):
    """A file that could not be written: ``str()`` is one line naming it and why (``strerror``), ``errno``
    the cause's (``errno.ENOSPC`` for a full disk)."""

    def __str__(self) -> str:
        return str(self.strerror)


def write_failed(path: Path | str, cause: OSError) -> WriteFailed:
    """``cause`` (an OSError while writing ``path``) as the WriteFailed that names ``path``."""
    why = cause.strerror or str(cause) or type(cause).__name__
    return WriteFailed(cause.errno, f"cannot write {path}: {why[:1].lower()}{why[1:]}")


class _Watched:
    """A file object whose ``write`` remembers the OSError it raised (what a C++ writer then hides)."""

    def __init__(self, f):
        self._f = f
        self.error: OSError | None = None

    def write(self, data):
        try:
            return self._f.write(data)
        except OSError as exc:
            self.error = exc
            raise

    def __getattr__(self, name: str) -> Any:
        return getattr(self._f, name)


def write_atomic(path: Path | str, write: Callable[[Any], None], mode: str = "w") -> None:
    """``write(f)`` into a temporary file beside ``path`` (opened in ``mode``, "w" or "wb"), fsync, then
    rename it over ``path`` with the usual mode (0666 less the umask); its directory is made if missing.
    WriteFailed where the file system refuses."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as exc:
        raise write_failed(path, exc) from None
    watched = None
    try:
        with os.fdopen(fd, mode) as f:
            watched = _Watched(f)
            write(watched)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o666 & ~_UMASK)  # mkstemp makes 0600 files: give the result the usual mode
        os.replace(tmp, path)
    except BaseException as exc:
        Path(tmp).unlink(missing_ok=True)
        cause = (
            exc
            if isinstance(exc, OSError) and not isinstance(exc, WriteFailed)
            else (watched.error if watched is not None else None)
        )
        if cause is not None:
            raise write_failed(path, cause) from None
        raise
