"""Where a command writes its outputs (``--out``, ``--offline-dir``): refused before any work where
nothing could be written there (a file in the way, a read-only file system, no permission) or where its
file system has less than ``MIN_FREE_BYTES`` free (ConfigError: exit 2 from the CLI), rather than failing
half-way; and what a run directory keeps of its start (``config.yaml``, ``layout.json``), which a resume
checks. A disk that fills later fails the write that finds it full (``atomic.WriteFailed``: one line
naming the file, exit 1), the files written before it whole."""

from __future__ import annotations

import dataclasses
import json
import os
import tempfile
from pathlib import Path
from typing import Callable

from bresa_agent import atomic
from bresa_agent.config import UPDATE_KEYS, ConfigError, RunConfig, saved_run_text
from bresa_agent.yaml_values import dotted

MIN_FREE_BYTES = 16 * 2**20
"""The least free space a command starts with on the file system of its outputs: a run's checkpoint holds
its replay buffers (megabytes), and is written beside the previous one before it replaces it."""


def check_out_dir(out: Path, flag: str = "--out") -> None:
    """ConfigError where ``out`` cannot be made or written: a file in its place or above it, its nearest
    existing directory not writable, or under ``MIN_FREE_BYTES`` free there."""
    out = Path(out)
    above = next((p for p in [out.absolute(), *out.absolute().parents] if p.exists()), None)
    if above is not None and not above.is_dir():
        raise ConfigError(f"{flag} {out}: {above} is a file, not a directory")
    if above is not None:  # a directory made and removed there (os.access passes root on /proc, read-only mounts)
        try:
            os.rmdir(tempfile.mkdtemp(prefix=".bresa-probe-", dir=above))
        except OSError as exc:
            raise ConfigError(f"{flag} {out}: cannot write in {above} ({exc.strerror or exc})") from None
        fs = os.statvfs(above)
        if fs.f_bavail * fs.f_frsize < MIN_FREE_BYTES:
            raise ConfigError(
                f"{flag} {out}: {fs.f_bavail * fs.f_frsize / 2**20:.1f} MiB free on the file system "
                f"of {above}, under the {MIN_FREE_BYTES // 2**20} MiB a run needs; free some space or "
                "choose another directory"
            )


def layout_json(run: RunConfig) -> str:
    """The contents of the run's layout file and, on the maze, its scene's physics version
    (``SCENE_VERSION``), as the run directory keeps them (``layout.json``): a resume with an edited layout
    (its path unchanged) or on another scene is refused."""
    held = {"layout": dataclasses.asdict(run.env.load_layout())}
    if run.physics_version is not None:
        held["scene_version"] = run.physics_version
    return json.dumps(held, sort_keys=True, indent=1, default=lambda a: a.tolist()) + "\n"


def config_differences(saved: RunConfig, run: RunConfig) -> list[str]:
    """The dotted keys (``agent.gamma_safe``) whose values differ between a saved run and this one."""
    before, now = dotted(saved.to_dict()), dotted(run.to_dict())
    return [k for k in {**before, **now} if before.get(k) != now.get(k)]


KEPT_ON_RESUME = tuple(f"agent.{key}" for key in UPDATE_KEYS)
"""How a run computes, not what it learns: a resumed run, and a study's rerun, keep the values their
directory was saved with unless the command sets them (a run saved before ``sac_update`` or
``safety_update`` resumes as autograd, the update it was trained with, so that it goes on bit for bit)."""


def keep_saved(saved: RunConfig, run: RunConfig, given: Callable[[str], bool]) -> RunConfig:
    """``run`` with the saved values of the ``KEPT_ON_RESUME`` keys that ``given(key)`` says the command
    does not set."""
    for key in KEPT_ON_RESUME:
        if not given(key):
            section, field = key.split(".")
            value = getattr(getattr(saved, section), field)
            run = dataclasses.replace(run, **{section: dataclasses.replace(getattr(run, section), **{field: value})})
    return run


def check_layout(run: RunConfig, out: Path, began: str, remedy: str) -> None:
    """ConfigError where ``out/layout.json`` (kept when ``began`` there) differs from the run's layout and
    scene now: its data and checkpoints came from the other one."""
    held = Path(out) / "layout.json"
    if held.is_file() and held.read_text() != layout_json(run):
        raise ConfigError(
            f"the layout file {run.env.layout} or the scene has changed since {began} in {out} "
            f"began (as they were then: {held}); restore them, or {remedy}"
        )


def begin_run_dir(run: RunConfig, out: Path) -> None:
    """``out/config.yaml`` and ``out/layout.json`` (kept from the run's first call; a run begun before it was
    kept gets it at its next), or ConfigError where ``out`` cannot be written."""
    try:
        out.mkdir(parents=True, exist_ok=True)
        atomic.write_text(out / "config.yaml", saved_run_text(run))
        if not (out / "layout.json").is_file():
            atomic.write_text(out / "layout.json", layout_json(run))
    except OSError as exc:
        raise ConfigError(f"--out {out}: cannot write the run there ({exc.strerror or exc})") from None
