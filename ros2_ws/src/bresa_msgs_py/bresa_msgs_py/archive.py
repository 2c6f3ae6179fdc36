"""Whether a zip archive is whole: torch's checkpoints (``torch.save``) and TorchScript files
(``torch.jit.save``) are zip archives with a CRC-32 per record, which ``torch.load`` and ``torch.jit.load``
do not check. A file whose bytes changed after it was written (a bad copy, a failing disk) can therefore load
with other weights, silently (a NaN policy, a critic that answers something else). Here, below the agent and
the controller, which both load such files; a read of the whole file, without unpickling anything."""

from __future__ import annotations

import zipfile
from pathlib import Path


def archive_damage(path: Path | str) -> str | None:
    """Why the zip archive at ``path`` is not whole (truncated, not a zip, a record that fails its CRC-32),
    or None where it is. OSError where it cannot be read."""
    try:
        with zipfile.ZipFile(path) as archive:
            bad = archive.testzip()
    except zipfile.BadZipFile as exc:
        return f"not a whole zip archive: {exc}"
    except OSError:
        raise
    except Exception as exc:  # a damaged header: zipfile's struct, zlib, EOF and value errors
        return f"not a whole zip archive: {type(exc).__name__}: {exc}"
    if bad is not None:
        return f"its record {bad} fails its CRC-32 check: its bytes changed after it was written"
    return None
