"""The safety critic in the controller: a TorchScript file exported by the agent (``bresa_core.critic_file``).

The controller never imports the training code: it loads the file, checks its format and dimensions,
and evaluates eps_risk = Q_risk(s_hat, a_hat) on every tick (batch 1, no autograd, one thread).

The TorchScript file is the contract; the evaluator is chosen at load. When the module holds the
agent's export (the normalization buffers and the twin ensemble's ``q.layers.*`` parameters), its
parameters run in ``EnsembleMLP`` (compiled with numba), after a check that both agree on random inputs; any other
module runs in TorchScript. In the node graph (lockstep with Q_risk on every
tick, as ``bresa bench graph`` runs it) a TorchScript critic takes a large share of the controller's tick:
the controller sleeps between joint states, and a batch-1 TorchScript call after a sleep runs cold, several
times the compiled forward's time (back to back the two are close).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch

from bresa_core.critic_file import FORMAT
from bresa_core.ensemble_mlp import EnsembleMLP
from bresa_msgs_py.archive import archive_damage
from bresa_msgs_py.events import ACTION_DIM, STATE_DIM

AGREEMENT_ATOL = 1e-5
"""The compiled evaluator must give the TorchScript module's risk within this, or the file is refused."""


class CriticLoadError(RuntimeError):
    """The critic file is missing, not TorchScript, of another format, or of the wrong dimensions."""


class TorchScriptCritic:
    """Q_risk from a TorchScript file; ``risk(state, minor_action)`` in env units."""

    def __init__(self, path: str | Path, obs_dim: int = STATE_DIM, act_dim: int = ACTION_DIM):
        self.path = Path(path)
        extra = {"bresa.json": ""}
        try:
            damage = archive_damage(self.path)  # (torch.jit.load would load changed weights, silently)
        except OSError as exc:
            raise CriticLoadError(f"cannot load the critic {self.path}: {exc.strerror or exc}") from None
        if damage is not None:
            raise CriticLoadError(f"cannot load the critic {self.path}: {damage}")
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
            raise CriticLoadError(
                f"{self.path}: critic of (s, a) dims ({meta.get('obs_dim')}, {meta.get('act_dim')}), "
                f"expected ({obs_dim}, {act_dim})"
            )
        try:
            self.version = int(meta.get("version", 0))
        except (TypeError, ValueError):
            raise CriticLoadError(
                f"{self.path}: version {meta.get('version')!r} in bresa.json, expected an integer"
            ) from None
        self.module.eval()
        self._obs = torch.zeros(1, obs_dim)
        self._act = torch.zeros(1, act_dim)
        self._obs_np, self._act_np = self._obs.numpy(), self._act.numpy()
        self._check_outputs(obs_dim, act_dim)  # (and the warm-up)
        self._mlp = self._compiled_evaluator(obs_dim, act_dim)
        self.evaluator = "compiled" if self._mlp is not None else "torchscript"
        """Which evaluator ``risk`` runs: ``compiled`` (``EnsembleMLP``) for the agent's export, ``torchscript``
        for other modules."""
        if self._mlp is not None:
            self._check_agreement(obs_dim, act_dim)

    def _compiled_evaluator(self, obs_dim: int, act_dim: int) -> EnsembleMLP | None:
        """The module's parameters in an ``EnsembleMLP`` with its normalization, if it has the export's layout."""
        state = {k: v.detach().numpy() for k, v in self.module.state_dict().items()}
        norm = ("obs_center", "obs_scale", "act_center", "act_scale")
        layers, i = [], 0
        while f"q.layers.{i}.weight" in state and f"q.layers.{i}.bias" in state:
            layers.append((state[f"q.layers.{i}.weight"], state[f"q.layers.{i}.bias"]))
            i += 1
        if not layers or len(state) != len(norm) + 2 * len(layers) or not all(k in state for k in norm):
            return None
        center = np.concatenate([state["obs_center"].reshape(-1), state["act_center"].reshape(-1)])
        scale = np.concatenate([state["obs_scale"].reshape(-1), state["act_scale"].reshape(-1)])
        try:
            mlp = EnsembleMLP(
                [(np.ascontiguousarray(w, np.float32), np.ascontiguousarray(b, np.float32)) for w, b in layers],
                True,
                center,
                scale,
            )
        except ValueError:
            return None
        if mlp.in_features != obs_dim + act_dim:
            return None
        self._obs_center, self._obs_scale = center[:obs_dim], scale[:obs_dim]
        self._act_center, self._act_scale = center[obs_dim:], scale[obs_dim:]
        return mlp

    def _check_outputs(self, obs_dim: int, act_dim: int, samples: int = 32) -> None:
        """One risk in [0, 1] for (s, a) = 0 and for random ones at the scale of positions and of forces."""
        rng = np.random.default_rng(0)
        probes = [(np.zeros(obs_dim), np.zeros(act_dim))] + [
            (rng.normal(0.0, scale, obs_dim), rng.normal(0.0, scale, act_dim))
            for scale in (1.0, 30.0)
            for _ in range(samples // 2)
        ]
        for s, a in probes:
            self._obs_np[0], self._act_np[0] = s, a
            try:
                with torch.inference_mode():
                    out = self.module(self._obs, self._act)
            except RuntimeError as exc:  # TorchScript's errors at run time
                raise CriticLoadError(f"{self.path}: the module fails on (s, a): {str(exc).splitlines()[0]}") from exc
            if not isinstance(out, torch.Tensor) or tuple(out.shape) not in ((1,), (1, 1)):
                got = tuple(out.shape) if isinstance(out, torch.Tensor) else type(out).__name__
                raise CriticLoadError(
                    f"{self.path}: the module gives {got} for one (s, a), expected one risk, of shape (1,) or (1, 1)"
                )
            if not 0.0 <= float(out.reshape(-1)[0]) <= 1.0:
                raise CriticLoadError(
                    f"{self.path}: risk {float(out.reshape(-1)[0])} outside [0, 1] at s = "
                    f"{np.round(s, 3).tolist()}, a = {np.round(a, 3).tolist()}"
                )

    def _check_agreement(self, obs_dim: int, act_dim: int, samples: int = 16) -> None:
        rng = np.random.default_rng(0)
        for _ in range(samples):  # around the normalization's range, and well outside it
            s = self._obs_center + self._obs_scale * rng.uniform(-2.0, 2.0, obs_dim)
            a = self._act_center + self._act_scale * rng.uniform(-2.0, 2.0, act_dim)
            fast, reference = self.risk(s, a), self._torchscript_risk(s, a)
            if not abs(fast - reference) <= AGREEMENT_ATOL:
                raise CriticLoadError(
                    f"{self.path}: the compiled evaluator gives {fast} where the TorchScript module "
                    f"gives {reference}; refusing the file"
                )

    def _torchscript_risk(self, state: np.ndarray, minor_action: np.ndarray) -> float:
        self._obs_np[0] = state
        self._act_np[0] = minor_action
        with torch.inference_mode():
            return float(self.module(self._obs, self._act)[0])

    def risk(self, state: np.ndarray, minor_action: np.ndarray) -> float:
        """eps_risk = Q_risk(s_hat, a_hat), env units, by ``evaluator``."""
        if self._mlp is None:
            return self._torchscript_risk(state, minor_action)
        return self._mlp.max_output(state, minor_action)
