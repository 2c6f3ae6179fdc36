"""SAC, the task policy pi_task (Haarnoja et al. 2018; Sec. IV-B), in normalized units.

``update(batch)`` reads in the paper's order: critic target under no_grad, critic loss and step,
actor loss and step (critics frozen), temperature step, Polyak update.
"""

from __future__ import annotations

import copy

import numpy as np
import torch

from bresa_agent.config import check_update
from bresa_agent.learning.networks import SquashedGaussianActor, TwinQ, adam, polyak
from bresa_agent.learning.replay_buffer import Batch
from bresa_agent.learning.sac_explicit import ExplicitUpdate
from bresa_agent.learning.tensor_views import explicit_or_autograd


class SAC:
    """Soft actor-critic with twin critics and (optionally) an auto-tuned temperature."""

    def __init__(
        self,
        obs_dim: int,
        act_dim: int,
        hidden: tuple[int, ...],
        gamma: float,
        lr: float,
        tau: float,
        alpha: float,
        auto_alpha: bool,
        reward_scale: float = 1.0,
        terminal_on_violation: bool = False,
        update: str = "autograd",
    ):
        self.actor = SquashedGaussianActor(obs_dim, act_dim, hidden)
        self.critic = TwinQ(obs_dim, act_dim, hidden)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        self.log_alpha = torch.tensor(float(np.log(alpha)), requires_grad=auto_alpha)
        self.target_entropy = -float(act_dim)
        self.actor_opt = adam(self.actor.parameters(), lr)
        self.critic_opt = adam(self.critic.parameters(), lr)
        self.alpha_opt = torch.optim.Adam([self.log_alpha], lr=lr) if auto_alpha else None
        self.gamma, self.tau, self.reward_scale = gamma, tau, reward_scale
        self.terminal_on_violation = terminal_on_violation
        check_update(update)
        self._explicit = explicit_or_autograd(lambda: ExplicitUpdate(self), "SAC") if update == "explicit" else None

    @torch.no_grad()
    def act(self, obs: np.ndarray, deterministic: bool = False) -> np.ndarray:
        """pi_task(s) for one normalized observation; a normalized action in [-1, 1]."""
        o = torch.from_numpy(np.asarray(obs, np.float32)).unsqueeze(0)
        a = self.actor.mean_action(o) if deterministic else self.actor.sample(o)[0]
        return a[0].numpy().astype(np.float64)

    def update(self, batch: Batch) -> dict[str, float]:
        if self._explicit is not None:  # the same update, its gradients written out (``sac_explicit``)
            return self._explicit(batch)
        alpha = self.log_alpha.detach().exp()
        terminal = torch.maximum(batch.done, batch.cost) if self.terminal_on_violation else batch.done
        with torch.no_grad():  # soft Bellman target
            next_a, next_logp = self.actor.sample(batch.next_obs)
            q_next = self.critic_target(batch.next_obs, next_a).min(0).values - alpha * next_logp
            target = self.reward_scale * batch.reward + (1.0 - terminal) * self.gamma * q_next
        q = self.critic(batch.obs, batch.action)
        critic_loss = (q - target).pow(2).mean(1).sum()
        self.critic_opt.zero_grad(set_to_none=True)
        critic_loss.backward()
        self.critic_opt.step()

        self.critic.requires_grad_(False)  # the actor's gradient flows through Q, not into it
        a, logp = self.actor.sample(batch.obs)
        q_pi = self.critic(batch.obs, a).min(0).values
        actor_loss = (alpha * logp - q_pi).mean()
        self.actor_opt.zero_grad(set_to_none=True)
        actor_loss.backward()
        self.actor_opt.step()
        self.critic.requires_grad_(True)

        out = {"sac/critic_loss": critic_loss.item(), "sac/actor_loss": actor_loss.item(), "sac/alpha": alpha.item()}
        if self.alpha_opt is not None:
            alpha_loss = -(self.log_alpha * (logp.detach() + self.target_entropy)).mean()
            self.alpha_opt.zero_grad(set_to_none=True)
            alpha_loss.backward()
            self.alpha_opt.step()
            out["sac/entropy"] = -logp.detach().mean().item()
        polyak(self.critic_target, self.critic, self.tau)
        return out

    def state_dict(self) -> dict:
        return {
            "actor": self.actor.state_dict(),
            "critic": self.critic.state_dict(),
            "critic_target": self.critic_target.state_dict(),
            "log_alpha": self.log_alpha.detach().clone(),
            "actor_opt": self.actor_opt.state_dict(),
            "critic_opt": self.critic_opt.state_dict(),
            "alpha_opt": self.alpha_opt.state_dict() if self.alpha_opt else None,
        }

    def load_state_dict(self, state: dict) -> None:
        self.actor.load_state_dict(state["actor"])
        self.critic.load_state_dict(state["critic"])
        self.critic_target.load_state_dict(state["critic_target"])
        with torch.no_grad():
            self.log_alpha.copy_(state["log_alpha"])
        self.actor_opt.load_state_dict(state["actor_opt"])
        self.critic_opt.load_state_dict(state["critic_opt"])
        if self.alpha_opt is not None and state["alpha_opt"] is not None:
            self.alpha_opt.load_state_dict(state["alpha_opt"])
