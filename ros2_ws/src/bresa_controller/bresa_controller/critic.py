"""The safety critic in the controller: a TorchScript file exported by the agent (``critic_export``).

The controller never imports the training code: it loads the file, checks its format and dimensions,
and evaluates eps_risk = Q_risk(s_hat, a_hat) on every tick (batch 1, no autograd, one thread).
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch

FORMAT = "bresa-critic-1"


class CriticLoadError(RuntimeError):
    """The critic file is missing, not TorchScript, of another format, or of the wrong dimensions."""


class TorchScriptCritic:
    """Q_risk from a TorchScript file; ``risk(state, minor_action)`` in env units."""

    def __init__(self, path: str | Path, obs_dim: int = 12, act_dim: int = 4):
        self.path = Path(path)
        extra = {"bresa.json": ""}
        try:
            self.module = torch.jit.load(str(self.path), map_location="cpu", _extra_files=extra)
        except Exception as exc:  # torch raises RuntimeError or ValueError, with long messages
            raise CriticLoadError(f"cannot load the critic {self.path}: {str(exc).splitlines()[0]}") from exc
        try:
            meta = json.loads(extra["bresa.json"] or "{}")
        except json.JSONDecodeError as exc:
            raise CriticLoadError(f"{self.path}: unreadable bresa.json metadata") from exc
        if meta.get("format") != FORMAT:
            raise CriticLoadError(f"{self.path}: format {meta.get('format')!r}, expected {FORMAT!r}")
        if (meta.get("obs_dim"), meta.get("act_dim")) != (obs_dim, act_dim):
            raise CriticLoadError(f"{self.path}: critic of (s, a) dims ({meta.get('obs_dim')}, {meta.get('act_dim')}), "
                                  f"expected ({obs_dim}, {act_dim})")
        self.version = int(meta.get("version", 0))
        self.module.eval()
        self._obs = torch.zeros(1, obs_dim)
        self._act = torch.zeros(1, act_dim)
        self._obs_np, self._act_np = self._obs.numpy(), self._act.numpy()
        risk = self.risk(np.zeros(obs_dim), np.zeros(act_dim))  # a first call: warm-up and a sanity check
        if not 0.0 <= risk <= 1.0:
            raise CriticLoadError(f"{self.path}: risk {risk} outside [0, 1]")

    def risk(self, state: np.ndarray, minor_action: np.ndarray) -> float:
        """eps_risk = Q_risk(s_hat, a_hat), env units."""
        self._obs_np[0] = state
        self._act_np[0] = minor_action
        with torch.inference_mode():
            return float(self.module(self._obs, self._act)[0])
