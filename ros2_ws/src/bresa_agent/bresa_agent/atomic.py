"""Atomic file writes: write a sibling temporary file, fsync, then rename over the target
(``bresa_msgs_py.atomic_write``, the one implementation). A write the file system refuses (the disk full,
read-only, no permission) raises ``WriteFailed`` naming the file and why; the file before stays whole."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path
from typing import Any, Callable, Sequence

from bresa_msgs_py.atomic_write import WriteFailed, write_atomic, write_failed

__all__ = [
    "WriteFailed",
    "write_failed",
    "csv_text",
    "save_figure",
    "torch_jit_save",
    "torch_save",
    "write_bytes",
    "write_csv",
    "write_json",
    "write_text",
]


def _atomic(path: Path, write: Callable[[Any], None], mode: str) -> None:
    write_atomic(path, write, mode)


def write_text(path: Path, text: str) -> None:
    _atomic(path, lambda f: f.write(text), "w")


def write_bytes(path: Path, data: bytes) -> None:
    _atomic(path, lambda f: f.write(data), "wb")


def write_json(path: Path, data: Any) -> None:
    write_text(path, json.dumps(data, indent=2) + "\n")


def csv_text(rows: Sequence[dict[str, Any]], fields: Sequence[str]) -> str:
    """``rows`` as CSV with a header of ``fields``, as ``write_csv`` writes them."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(fields))
    writer.writeheader()
    writer.writerows(rows)
    return buf.getvalue()


def write_csv(path: Path, rows: Sequence[dict[str, Any]], fields: Sequence[str]) -> None:
    write_text(path, csv_text(rows, fields))


def torch_save(path: Path, obj: Any) -> None:
    import torch  # (here: the CLI imports this module for WriteFailed, without torch)

    _atomic(path, lambda f: torch.save(obj, f), "wb")


def save_figure(path: Path, fig, **savefig_kwargs: Any) -> None:
    """A matplotlib figure, in the format the suffix names (a plot half-written by a kill is never left)."""
    _atomic(path, lambda f: fig.savefig(f, format=Path(path).suffix.lstrip(".") or "png", **savefig_kwargs), "wb")


def torch_jit_save(path: Path, module: Any, extra_files: dict[str, str] | None = None) -> None:
    """A TorchScript module (``torch.jit.save``, with ``extra_files`` stored beside it in the archive)."""
    import torch

    _atomic(path, lambda f: torch.jit.save(module, f, _extra_files=extra_files or {}), "wb")
