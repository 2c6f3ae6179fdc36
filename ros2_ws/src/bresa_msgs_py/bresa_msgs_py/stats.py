"""The timing file a node writes at exit for ``bresa bench graph`` (its ``stats_path`` parameter).

Written whole or not at all (``atomic_write``: a temporary file, fsynced, renamed over it): the benchmark
reads it after the node has exited, and a node killed while writing leaves the previous file, never half
a one.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from bresa_msgs_py.atomic_write import write_atomic


def check_stats_path(path: str) -> None:
    """ValueError when ``path`` (written at exit) is in no directory: the error at start-up, not at the end."""
    if path and not Path(path).absolute().parent.is_dir():
        raise ValueError(f"stats_path {path}: {Path(path).absolute().parent} is not a directory")


def write_stats(path: str, data: dict[str, Any]) -> None:
    """``data`` as JSON to ``path``; an empty path writes nothing."""
    if not path:
        return
    text = json.dumps(data)
    write_atomic(Path(path), lambda f: f.write(text))
