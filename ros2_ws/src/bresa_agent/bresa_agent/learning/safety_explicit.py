"""The safety update with its gradients written out (``agent.safety_update: explicit``): Q_risk's TD step
(``SafetyCritic.update``) and pi_rec's DDPG step (``RecoveryPolicy.update``), one compiled call each.

The same updates as under autograd, in the same order and on the same tensors: the gradients of the same
losses go into the parameters' ``.grad``, torch's Adam step runs on the same optimizers' state, and the
target critic is averaged the same way. So checkpoints, the reflex's evaluator (``TwinQ.numpy_forward``,
which views the same parameters) and the other implementation see every step; the two differ by float
rounding only (``test_safety_explicit`` bounds it). What is faster, as in ``sac_explicit``: no autograd
graph, the element-wise passes fused into loops, and pi_rec's backward through max(sigmoid(Q1),
sigmoid(Q2)) runs each member on the rows where it is the maximum only. The kernels are in
``explicit_kernels``; two hidden layers and twin members (the paper's 256-256), other shapes take
``safety_update: autograd``.
"""

from __future__ import annotations

import numpy as np
import torch

from bresa_agent.learning.explicit_kernels import max_risk, polyak, recovery_grad, risk_grad
from bresa_agent.learning.tensor_views import Adam, f32, grad_views, layer_params, two_hidden, views, where


def _rows(obs: np.ndarray, action: torch.Tensor) -> np.ndarray:
    return np.concatenate([obs, f32(action)], axis=1)


def _ensemble(q) -> list[torch.Tensor]:
    """A ``TwinQ``'s parameters, (weight, bias) per layer, checked to be two members of two hidden layers."""
    two_hidden(list(q.layers), "safety")
    if q.n != 2:
        raise ValueError(f"the explicit safety update needs twin members, got {q.n}")
    return layer_params(q.layers)


class ExplicitRiskUpdate:
    """``SafetyCritic.update`` on numpy views of the critic's tensors (made again where one has moved)."""

    def __init__(self, critic):
        self.critic = critic
        self.params, self.targets = _ensemble(critic.q), _ensemble(critic.q_target)
        self._pointers: tuple[int, ...] = ()  # bound at the first update, when the optimizer's state is made

    def _where(self) -> tuple[int, ...]:
        return where((*self.params, *self.targets), self.params, (self.critic.opt,))

    def _bind(self) -> None:
        self.W, self.b = views(self.params[0::2]), views(self.params[1::2])
        self.gW, self.gb = grad_views(self.params[0::2]), grad_views(self.params[1::2])
        self.TW, self.Tb = views(self.targets[0::2]), views(self.targets[1::2])
        self.opt = Adam(self.critic.opt)
        self.opt.bind()
        self._pointers = self._where()

    def __call__(self, batch, next_action: torch.Tensor, shield: tuple[torch.Tensor, float] | None) -> dict[str, float]:
        c = self.critic
        if self._where() != self._pointers:
            self._bind()
        next_obs, cost = f32(batch.next_obs), f32(batch.cost)
        q_next = max_risk(_rows(next_obs, next_action), self.TW, self.Tb)
        if shield is not None:
            recovery_action, eps_safe = shield
            q_next = np.where(q_next > eps_safe, max_risk(_rows(next_obs, recovery_action), self.TW, self.Tb), q_next)
        if batch.has_next_action is not None:  # a segment's continuation: the trajectory carried on
            q_continued = max_risk(_rows(next_obs, batch.next_action), self.TW, self.Tb)
            q_next = np.where(f32(batch.has_next_action) > 0.5, q_continued, q_next)
        target = cost + (np.float32(1.0) - np.maximum(cost, f32(batch.done))) * np.float32(c.gamma_safe) * q_next
        loss, risk_mean = risk_grad(
            _rows(f32(batch.obs), batch.action), target, self.W, self.b, self.gW, self.gb, c.loss == "bce"
        )
        self.opt.step()
        polyak(self.TW, self.Tb, self.W, self.b, c.tau)
        return {"safety/critic_loss": float(loss), "safety/risk_mean": float(risk_mean)}


class ExplicitRecoveryUpdate:
    """``RecoveryPolicy.update`` on numpy views of the actor's tensors and of the safety critic's."""

    def __init__(self, policy):
        linears = [m for m in policy.actor.net if isinstance(m, torch.nn.Linear)]
        two_hidden(linears, "recovery")
        self.policy = policy
        self.params = layer_params(linears)
        self.critic_params: list[torch.Tensor] = []
        self._pointers: tuple[int, ...] = ()

    def _where(self) -> tuple[int, ...]:
        return where((*self.params, *self.critic_params), self.params, (self.policy.opt,))

    def _bind(self, safety_critic) -> None:
        self.critic_params = _ensemble(safety_critic.q)
        self.R, self.gR = views(self.params), grad_views(self.params)
        self.W, self.b = views(self.critic_params[0::2]), views(self.critic_params[1::2])
        self.opt = Adam(self.policy.opt)
        self.opt.bind()
        self._pointers = self._where()

    def __call__(self, batch, safety_critic) -> dict[str, float]:
        if (
            not self.critic_params
            or self.critic_params[0] is not safety_critic.q.layers[0].weight
            or self._where() != self._pointers
        ):  # (another critic, or a tensor moved)
            self._bind(safety_critic)
        risk = recovery_grad(self.R, self.gR, self.W, self.b, f32(batch.obs))
        self.opt.step()
        return {"recovery/risk": float(risk)}
