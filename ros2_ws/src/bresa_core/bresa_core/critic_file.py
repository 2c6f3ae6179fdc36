"""The critic file: Q_risk as a self-contained TorchScript file, the contract between the agent, which
writes it, and the controller node, which loads it (``bresa_controller.critic``).

The file maps env-unit (s_hat, a_hat) to the risk max_i sigmoid(Q_i(norm(s), norm(a))) in [0, 1], with the
normalization inside, so its reader needs neither the training code nor the normalizer. The module holds
the normalization buffers (``obs_center``, ``obs_scale``, ``act_center``, ``act_scale``) and the twin
ensemble's layers (``q.layers.<i>.weight`` (n, in, out), ``q.layers.<i>.bias`` (n, 1, out)): the layout of
``EnsembleMLP``, which the controller runs the parameters in. Its ``bresa.json`` extra file says the format,
the dimensions and the version. The write is atomic (a temporary sibling, then a rename), so a controller
never loads a half-written file.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import torch
from torch import nn

from bresa_msgs_py.atomic_write import write_atomic

FORMAT = "bresa-critic-1"
"""``bresa.json``'s ``format``: what the writer writes and the reader expects, named once."""


class _Dense(nn.Module):
    """One layer of every member: (n, B, in) -> (n, B, out), x @ weight + bias."""

    def __init__(self, weight: torch.Tensor, bias: torch.Tensor):
        super().__init__()
        self.weight = nn.Parameter(weight, requires_grad=False)
        self.bias = nn.Parameter(bias, requires_grad=False)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.baddbmm(self.bias, x, self.weight)


class _Ensemble(nn.Module):
    """``n`` ReLU MLPs as one ensemble: (B, in) -> (n, B) outputs before the sigmoid."""

    def __init__(self, layers: Sequence[tuple[Any, Any]]):
        super().__init__()
        tensors = [
            (torch.tensor(np.asarray(w), dtype=torch.float32), torch.tensor(np.asarray(b), dtype=torch.float32))
            for w, b in layers
        ]
        self.n = tensors[0][0].shape[0]
        self.layers = nn.ModuleList(_Dense(w, b) for w, b in tensors)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = x.unsqueeze(0).expand(self.n, -1, -1)
        last = len(self.layers) - 1
        for i, layer in enumerate(self.layers):
            x = layer(x)
            if i < last:
                x = x.relu()
        return x.squeeze(-1)


class RiskModule(nn.Module):
    """eps_risk = max_i sigmoid(Q_i(norm(s), norm(a))), batched: (B, obs_dim), (B, act_dim) -> (B,).

    ``layers``: (weight (n, in, out), bias (n, 1, out)) per layer, as ``EnsembleMLP`` takes them (arrays or
    tensors, copied); the normalization is x = (input - center) / scale, for the state and the action."""

    def __init__(self, layers: Sequence[tuple[Any, Any]], obs_center, obs_scale, act_center, act_scale):
        super().__init__()
        for name, value in zip(
            ("obs_center", "obs_scale", "act_center", "act_scale"), (obs_center, obs_scale, act_center, act_scale)
        ):
            self.register_buffer(name, torch.tensor(np.asarray(value), dtype=torch.float32).reshape(-1))
        self.q = _Ensemble(layers)
        if self.q.layers[0].weight.shape[1] != self.obs_center.numel() + self.act_center.numel():
            raise ValueError(
                f"the first layer takes {self.q.layers[0].weight.shape[1]} inputs, the normalization has "
                f"{self.obs_center.numel()} + {self.act_center.numel()}"
            )

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        o = (obs - self.obs_center) / self.obs_scale
        a = (action - self.act_center) / self.act_scale
        return torch.sigmoid(self.q(torch.cat([o, a], dim=-1))).max(0).values


def write_critic(path: Path | str, module: RiskModule, version: int, **meta: Any) -> Path:
    """``module`` traced to TorchScript and written to ``path`` atomically, its ``bresa.json`` the format,
    the dimensions, ``version`` and ``meta``; returns the path."""
    module = module.eval()
    obs_dim, act_dim = module.obs_center.numel(), module.act_center.numel()
    scripted = torch.jit.trace(module, (torch.zeros(1, obs_dim), torch.zeros(1, act_dim)))
    info = {"format": FORMAT, "obs_dim": obs_dim, "act_dim": act_dim, "version": int(version), **meta}
    path = Path(path)
    write_atomic(path, lambda f: torch.jit.save(scripted, f, _extra_files={"bresa.json": json.dumps(info)}), "wb")
    return path
