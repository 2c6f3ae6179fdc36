"""Where a command writes its outputs (``--out``, ``--offline-dir``): refused before any work where
nothing could be written there (ConfigError: exit 2 from the CLI), rather than failing half-way."""
from __future__ import annotations

import os
import tempfile
from pathlib import Path

from bresa_agent.config import ConfigError


def check_out_dir(out: Path, flag: str = "--out") -> None:
    """ConfigError where ``out`` cannot be made or written: a file in its place or above it, or its nearest
    existing directory not writable."""
    out = Path(out)
    above = next((p for p in [out.absolute(), *out.absolute().parents] if p.exists()), None)
    if above is not None and not above.is_dir():
        raise ConfigError(f"{flag} {out}: {above} is a file, not a directory")
    if above is not None:  # a directory made and removed there (os.access passes root on /proc, read-only mounts)
        try:
            os.rmdir(tempfile.mkdtemp(prefix=".bresa-probe-", dir=above))
        except OSError as exc:
            raise ConfigError(f"{flag} {out}: cannot write in {above} ({exc.strerror or exc})") from None
