"""The networks: MLPs, twin Q ensembles, the squashed-Gaussian SAC actor, the deterministic DDPG actor.

All of them work in normalized units (observations and actions scaled to about [-1, 1]). The twin
critics are one ensemble whose layers run both members in one batched matmul.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from bresa_core.ensemble_mlp import EnsembleMLP

LOG_STD_MIN, LOG_STD_MAX = -5.0, 2.0


def mlp(sizes: list[int]) -> nn.Sequential:
    """Linear layers with ReLU between them (none after the last)."""
    layers: list[nn.Module] = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2:
            layers.append(nn.ReLU(inplace=True))
    return nn.Sequential(*layers)


class EnsembleLinear(nn.Module):
    """``n`` independent linear layers evaluated as one batched matmul: (n, B, in) -> (n, B, out)."""

    def __init__(self, n: int, in_features: int, out_features: int):
        super().__init__()
        self.weight = nn.Parameter(torch.empty(n, in_features, out_features))
        self.bias = nn.Parameter(torch.empty(n, 1, out_features))
        bound = 1.0 / math.sqrt(in_features)  # nn.Linear's default init, per member
        nn.init.uniform_(self.weight, -bound, bound)
        nn.init.uniform_(self.bias, -bound, bound)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.baddbmm(self.bias, x, self.weight)


class TwinQ(nn.Module):
    """Two Q(s, a) MLPs as one ensemble; ``forward`` gives (2, B). ``sigmoid`` for Q_risk in [0, 1]."""

    def __init__(self, obs_dim: int, act_dim: int, hidden: tuple[int, ...], sigmoid: bool = False, n: int = 2):
        super().__init__()
        sizes = [obs_dim + act_dim, *hidden, 1]
        self.n = n
        self.layers = nn.ModuleList(EnsembleLinear(n, sizes[i], sizes[i + 1]) for i in range(len(sizes) - 1))
        self.sigmoid = sigmoid

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        x = self.logits(obs, action)
        return torch.sigmoid(x) if self.sigmoid else x

    def logits(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """(2, B) outputs before the sigmoid (the Q-values themselves without ``sigmoid``)."""
        x = torch.cat([obs, action], dim=-1).unsqueeze(0).expand(self.n, -1, -1)
        for i, layer in enumerate(self.layers):
            x = layer(x)
            if i < len(self.layers) - 1:
                x = x.relu_()  # in place: the layer's output is not needed for its own backward
        return x.squeeze(-1)

    def numpy_forward(self, input_center=None, input_scale=None) -> EnsembleMLP:
        """A fast batch-1 evaluator (``bresa_core.ensemble_mlp``) on views of this module's
        parameters: no copies, so it sees every optimizer step at once. ``input_center``/``input_scale``
        (obs_dim + act_dim,) normalize its input first."""
        return EnsembleMLP(
            [(layer.weight.detach().numpy(), layer.bias.detach().numpy()) for layer in self.layers],
            self.sigmoid,
            input_center,
            input_scale,
        )


class SquashedGaussianActor(nn.Module):
    """SAC's policy: a ~ tanh(N(mu(s), sigma(s))), with the tanh log-probability correction."""

    def __init__(self, obs_dim: int, act_dim: int, hidden: tuple[int, ...]):
        super().__init__()
        self.trunk = mlp([obs_dim, *hidden])
        self.trunk.append(nn.ReLU(inplace=True))
        self.head = nn.Linear(hidden[-1], 2 * act_dim)
        self.act_dim = act_dim

    def _dist(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        mu, log_std = self.head(self.trunk(obs)).split(self.act_dim, dim=-1)
        log_std = LOG_STD_MIN + 0.5 * (LOG_STD_MAX - LOG_STD_MIN) * (torch.tanh(log_std) + 1.0)
        return mu, log_std

    def sample(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(action in [-1, 1], log pi(action | obs)) with the reparameterization trick."""
        mu, log_std = self._dist(obs)
        std = log_std.exp()
        eps = torch.randn_like(mu)
        u = mu + std * eps
        a = torch.tanh(u)
        log_prob = (-0.5 * eps.pow(2) - log_std - 0.5 * math.log(2 * math.pi)).sum(-1)
        log_prob = log_prob - (2.0 * (math.log(2.0) - u - nn.functional.softplus(-2.0 * u))).sum(-1)
        return a, log_prob

    def mean_action(self, obs: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self._dist(obs)[0])


class DeterministicActor(nn.Module):
    """DDPG's policy: a = tanh(f(s)) in [-1, 1]."""

    def __init__(self, obs_dim: int, act_dim: int, hidden: tuple[int, ...]):
        super().__init__()
        self.net = mlp([obs_dim, *hidden, act_dim])

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.net(obs))


def polyak(target: nn.Module, source: nn.Module, tau: float) -> None:
    """target <- (1 - tau) target + tau source, as one fused foreach op."""
    with torch.no_grad():
        torch._foreach_lerp_(list(target.parameters()), list(source.parameters()), tau)


def adam(params, lr: float) -> torch.optim.Adam:
    """Adam with the fused CPU kernel where this torch has it."""
    params = list(params)
    try:
        return torch.optim.Adam(params, lr=lr, fused=True)
    except (RuntimeError, TypeError):
        return torch.optim.Adam(params, lr=lr, foreach=True)
