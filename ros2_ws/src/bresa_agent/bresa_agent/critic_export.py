"""Export Q_risk as a self-contained TorchScript file for the controller node (the deployment contract).

The file maps env-unit (s_hat, a_hat) to the risk max(Q1, Q2) in [0, 1], with the agent's normalization
inside, so the controller needs neither the training code nor the normalizer. Its ``bresa.json`` extra
file says the format, the dimensions and the version; the write is atomic (a temporary sibling, then a
rename), so a controller never loads a half-written file.
"""

from __future__ import annotations

import copy
import json
import time
from pathlib import Path

import torch
from torch import nn

from bresa_agent import atomic
from bresa_agent.agent import Agent
from bresa_controller.critic import FORMAT  # the controller reads what this writes: one name


class RiskModule(nn.Module):
    """eps_risk = max_i sigmoid(Q_i(norm(s), norm(a))), batched: (B, obs_dim), (B, act_dim) -> (B,)."""

    def __init__(self, agent: Agent):
        super().__init__()
        norm = agent.norm
        for name in ("obs_center", "obs_scale", "act_center", "act_scale"):
            self.register_buffer(name, torch.as_tensor(getattr(norm, name), dtype=torch.float32))
        self.q = copy.deepcopy(agent.safety_critic.q).requires_grad_(False)

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        o = (obs - self.obs_center) / self.obs_scale
        a = (action - self.act_center) / self.act_scale
        return self.q(o, a).max(0).values


def export_critic(agent: Agent, path: Path, version: int) -> Path:
    """Write the TorchScript critic to ``path`` atomically; returns the path."""
    module = RiskModule(agent).eval()
    obs_dim = module.obs_center.numel()
    act_dim = module.act_center.numel()
    example = (torch.zeros(1, obs_dim), torch.zeros(1, act_dim))
    scripted = torch.jit.trace(module, example)
    meta = {
        "format": FORMAT,
        "obs_dim": obs_dim,
        "act_dim": act_dim,
        "version": int(version),
        "gamma_safe": agent.config.gamma_safe,
    }
    path = Path(path)
    atomic.torch_jit_save(path, scripted, {"bresa.json": json.dumps(meta)})
    return path


def first_version() -> int:
    """The version of a session's first export: microseconds since the epoch, so that a session's critics are
    newer than an earlier session's (a controller that outlived it loads only newer versions: a resumed
    training or a model test whose first critic counted from 1 again was skipped for the old one)."""
    return time.time_ns() // 1000
