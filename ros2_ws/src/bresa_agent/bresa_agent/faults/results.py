"""What "the same result" means for the kill faults: every file a run, a study or a model test keeps as its
result, read as it is written (CSV bytes; JSON without its wall times; a checkpoint's every tensor, array
and RNG state, bit for bit, without its wall time), so that an interrupted and resumed run can be held
against an uninterrupted one."""

from __future__ import annotations

import hashlib
import json
import struct
from pathlib import Path
from typing import Any

import numpy as np

TIMING = ("wall_s", "invocations", "started", "code", "timing")
"""JSON and checkpoint keys that say how long or where something ran (a key ending in ``_wall_s`` too)."""
SKIPPED = ("study.json", "config.yaml", "layout.json", "meta.json")
"""Files that describe the run rather than hold its result (``study.json``: its invocations and times)."""


def _timing(key: str) -> bool:
    return key in TIMING or key.endswith("_wall_s")


def _canonical(value: Any, out: list[bytes]) -> None:
    """Append a byte form of ``value`` that two values share only when they are equal bit for bit."""
    import torch

    if isinstance(value, dict):
        out.append(b"{")
        for key in sorted(value, key=str):
            if isinstance(key, str) and _timing(key):
                continue
            out.append(repr(key).encode())
            _canonical(value[key], out)
        out.append(b"}")
    elif isinstance(value, (list, tuple)):
        out.append(b"[")
        for item in value:
            _canonical(item, out)
        out.append(b"]")
    elif isinstance(value, torch.Tensor):
        t = value.detach().cpu().contiguous()
        out += [str(t.dtype).encode(), repr(tuple(t.shape)).encode(), t.reshape(-1).view(torch.uint8).numpy().tobytes()]
    elif isinstance(value, np.ndarray):
        a = np.ascontiguousarray(value)
        out += [a.dtype.str.encode(), repr(a.shape).encode(), a.tobytes()]
    elif isinstance(value, float):
        out.append(struct.pack("<d", value))
    else:
        out.append(repr(value).encode())


def file_digest(path: Path, relative: Path) -> str | None:
    """A digest of the result ``path`` holds (None: a file that is no result, as its ``relative`` path says:
    TensorBoard's, plots, locks, caches)."""
    if path.name in SKIPPED or path.name.endswith((".lock", ".tmp", ".png", ".npz")) or "tb" in relative.parts:
        return None
    parts: list[bytes] = []
    if path.suffix == ".csv":
        parts.append(path.read_bytes())
    elif path.suffix == ".json":
        _canonical(json.loads(path.read_text()), parts)
    elif path.suffix == ".pt":
        import torch

        _canonical(torch.load(path, weights_only=False), parts)
    else:
        return None
    return hashlib.sha256(b"\0".join(parts)).hexdigest()


def digest(root: Path) -> dict[str, str]:
    """``{relative path: digest}`` of every result file under ``root``."""
    found = {}
    for path in sorted(p for p in Path(root).rglob("*") if p.is_file()):
        d = file_digest(path, path.relative_to(root))
        if d is not None:
            found[str(path.relative_to(root))] = d
    return found


def differences(reference: dict[str, str], other: dict[str, str]) -> list[str]:
    """The result files that differ, or that one of the two lacks."""
    return sorted(k for k in {**reference, **other} if reference.get(k) != other.get(k))
