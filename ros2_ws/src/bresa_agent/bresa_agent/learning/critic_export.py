"""Export Q_risk as a self-contained TorchScript file for the controller node (the deployment contract).

The file (``bresa_core.critic_file``: its format, module and atomic writer) maps env-unit (s_hat, a_hat)
to the risk max(Q1, Q2) in [0, 1], with the agent's normalization inside, so the controller needs neither
the training code nor the normalizer. Here: the agent's twin Q_risk and normalization in that module.
"""

from __future__ import annotations

import time
from pathlib import Path

from bresa_agent.learning.agent import Agent
from bresa_core.critic_file import RiskModule, write_critic


def risk_module(agent: Agent) -> RiskModule:
    """The agent's Q_risk (a copy of its twin networks' weights) with its normalization, as the file holds it."""
    norm = agent.norm
    layers = [(layer.weight.detach(), layer.bias.detach()) for layer in agent.safety_critic.q.layers]
    return RiskModule(layers, norm.obs_center, norm.obs_scale, norm.act_center, norm.act_scale)


def export_critic(agent: Agent, path: Path, version: int) -> Path:
    """Write the TorchScript critic to ``path`` atomically; returns the path."""
    return write_critic(path, risk_module(agent), version, gamma_safe=agent.config.gamma_safe)


def first_version() -> int:
    """The version of a session's first export: microseconds since the epoch, so that a session's critics are
    newer than an earlier session's (a controller that outlived it loads only newer versions: a resumed
    training or a model test whose first critic counted from 1 again was skipped for the old one)."""
    return time.time_ns() // 1000
