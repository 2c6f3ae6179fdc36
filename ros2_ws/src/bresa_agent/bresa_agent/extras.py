"""The optional extras (``requirements-extras.txt``: Ray, Optuna, SQLAlchemy, Stable-Baselines3, imageio): a
command that needs one imports it through ``require``, before its work starts, so that a missing extra is the
command's one-line usage error (exit 2), not a traceback at the end of a model test."""

from __future__ import annotations

import importlib
from types import ModuleType

from bresa_agent.config_error import ConfigError

EXTRAS_FILE = "requirements-extras.txt"
"""Where the extras are pinned, beside requirements.txt at the repository's root."""


def require(module: str, what: str, package: str | None = None) -> ModuleType:
    """``module`` imported; ConfigError ("``what`` needs the ``package`` package: pip install -r
    requirements-extras.txt") where it is not installed. ``package``: the distribution's name where it is
    not the module's top-level name (``imageio.v3`` -> ``imageio``)."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        name = package or module.split(".")[0]
        raise ConfigError(f"{what} needs the {name} package, an extra: pip install -r {EXTRAS_FILE}") from exc
