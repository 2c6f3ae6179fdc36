"""The recovery policy pi_recovery, trained DDPG-style to minimize Q_risk(s, pi_rec(s)) (Recovery RL)."""

from __future__ import annotations

import numpy as np
import torch

from bresa_agent.config import check_update
from bresa_agent.learning.networks import DeterministicActor, adam
from bresa_agent.learning.replay_buffer import Batch
from bresa_agent.learning.safety_critic import SafetyCritic
from bresa_agent.learning.safety_explicit import ExplicitRecoveryUpdate
from bresa_agent.learning.tensor_views import explicit_or_autograd


class RecoveryPolicy:
    """A deterministic actor whose 'critic' is the safety critic: it descends the risk."""

    def __init__(
        self, obs_dim: int, act_dim: int, hidden: tuple[int, ...], lr: float, noise: float, update: str = "autograd"
    ):
        check_update(update)
        self.actor = DeterministicActor(obs_dim, act_dim, hidden)
        self.opt = adam(self.actor.parameters(), lr)
        self.noise = noise
        self._explicit = (
            explicit_or_autograd(lambda: ExplicitRecoveryUpdate(self), "pi_rec") if update == "explicit" else None
        )

    @torch.no_grad()
    def act(self, obs: np.ndarray, rng: np.random.Generator | None = None) -> np.ndarray:
        """pi_rec(s) in [-1, 1], with Gaussian exploration noise when ``rng`` is given."""
        a = self.actor(torch.from_numpy(np.asarray(obs, np.float32)).unsqueeze(0))[0].numpy().astype(np.float64)
        if rng is not None and self.noise > 0:
            a = np.clip(a + rng.normal(0.0, self.noise, a.shape), -1.0, 1.0)
        return a

    def update(self, batch: Batch, safety_critic: SafetyCritic) -> dict[str, float]:
        """One step down mean(Q_risk(s, pi_rec(s))), Q_risk held fixed."""
        if self._explicit is not None:  # the same step, its gradients written out (``safety_explicit``)
            return self._explicit(batch, safety_critic)
        safety_critic.q.requires_grad_(False)
        loss = safety_critic.risk_batch(batch.obs, self.actor(batch.obs)).mean()
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        self.opt.step()
        safety_critic.q.requires_grad_(True)
        return {"recovery/risk": loss.item()}

    def state_dict(self) -> dict:
        return {"actor": self.actor.state_dict(), "opt": self.opt.state_dict()}

    def load_state_dict(self, state: dict) -> None:
        self.actor.load_state_dict(state["actor"])
        self.opt.load_state_dict(state["opt"])
