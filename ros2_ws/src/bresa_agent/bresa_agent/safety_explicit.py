"""The safety update with its gradients written out (``agent.safety_update: explicit``): Q_risk's TD step
(``SafetyCritic.update``) and pi_rec's DDPG step (``RecoveryPolicy.update``), one compiled call each.

The same updates as under autograd, in the same order and on the same tensors: the gradients of the same
losses go into the parameters' ``.grad``, torch's Adam step runs on the same optimizers' state, and the
target critic is averaged the same way. So checkpoints, the reflex's evaluator (``TwinQ.numpy_forward``,
which views the same parameters) and the other implementation see every step; the two differ by float
rounding only (``test_safety_explicit`` bounds it). What is faster, as in ``sac_explicit``: no autograd
graph, the element-wise passes fused into loops, and pi_rec's backward through max(sigmoid(Q1),
sigmoid(Q2)) runs each member on the rows where it is the maximum only. The pieces are ``explicit_mlp``'s;
two hidden layers and twin members (the paper's 256-256), other shapes take ``safety_update: autograd``.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np
import torch

from bresa_agent.explicit_mlp import (JIT, Adam, grad_action, grad_views, member_backward, member_forward, mlp_backward,
                                      mlp_forward, polyak, sigmoid, two_hidden, views, where)


@nb.njit(**JIT)
def max_risk(x, W, b):
    """max_k sigmoid(Q_k) of the twin members at rows x (B,), no gradient."""
    return np.maximum(sigmoid(member_forward(x, W, b, 0)[2]), sigmoid(member_forward(x, W, b, 1)[2]))


@nb.njit(**JIT)
def risk_grad(x, target, W, b, gW, gb, bce):
    """Q_risk's loss to ``target``, the sum over members of the mean over rows of (sigmoid(l) - target)^2,
    or with ``bce`` of the cross-entropy of the logits l against it, and its gradient into ``gW``/``gb``;
    also the mean over rows of max_k sigmoid(l_k)."""
    n = x.shape[0]
    loss = 0.0
    risk = np.zeros(n, np.float32)
    for k in range(W[0].shape[0]):
        z1, z2, logit = member_forward(x, W, b, k)
        q = sigmoid(logit)
        dq = np.empty((n, 1), np.float32)
        s = 0.0
        for i in range(n):
            t, li, qi = target[i], logit[i], q[i]
            if bce:  # torch's stable form: max(l, 0) - l t + log(1 + exp(-|l|)); its gradient (sigmoid(l) - t)
                s += max(li, 0.0) - li * t + math.log1p(math.exp(-abs(li)))
                dq[i, 0] = (qi - t) / n
            else:  # through the sigmoid: its backward is g (1 - y) y
                e = qi - t
                s += e * e
                dq[i, 0] = np.float32(2.0 * e / n) * (np.float32(1.0) - qi) * qi
            risk[i] = max(risk[i], qi)
        loss += s / n
        member_backward(x, z1, z2, dq, W, gW, gb, k)
    return loss, risk.mean()


@nb.njit(**JIT)
def recovery_grad(R, gR, W, b, obs):
    """pi_rec's loss, the mean over rows of max_k sigmoid(Q_k(s, pi_rec(s))) with Q_risk held fixed, and
    its gradient into ``gR``; ``R`` the actor's (weight, bias) x 3, its output tanh(f(s))."""
    n, obs_dim = obs.shape
    h1, h2, out = mlp_forward(R, obs)
    a = np.tanh(out)
    x = np.empty((n, obs_dim + a.shape[1]), np.float32)
    x[:, :obs_dim], x[:, obs_dim:] = obs, a
    da, risk = grad_action(x, W, b, obs_dim, True)
    mlp_backward(R, gR, obs, h1, h2, da * (np.float32(1.0) - a * a))
    return risk.mean()


def _f32(t: torch.Tensor) -> np.ndarray:
    return np.ascontiguousarray(t.numpy(), np.float32)  # no copy where it is one


def _rows(obs: np.ndarray, action: torch.Tensor) -> np.ndarray:
    return np.concatenate([obs, _f32(action)], axis=1)


def _ensemble(q) -> list[torch.Tensor]:
    """A ``TwinQ``'s parameters, (weight, bias) per layer, checked to be two members of two hidden layers."""
    two_hidden(list(q.layers), "safety")
    if q.n != 2:
        raise ValueError(f"the explicit safety update needs twin members, got {q.n}")
    return [p for layer in q.layers for p in (layer.weight, layer.bias)]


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

    def __call__(self, batch, next_action: torch.Tensor, shield: tuple[torch.Tensor, float] | None
                 ) -> dict[str, float]:
        c = self.critic
        if self._where() != self._pointers:
            self._bind()
        next_obs, cost = _f32(batch.next_obs), _f32(batch.cost)
        q_next = max_risk(_rows(next_obs, next_action), self.TW, self.Tb)
        if shield is not None:
            recovery_action, eps_safe = shield
            q_next = np.where(q_next > eps_safe, max_risk(_rows(next_obs, recovery_action), self.TW, self.Tb), q_next)
        if batch.has_next_action is not None:  # a segment's continuation: the trajectory carried on
            q_continued = max_risk(_rows(next_obs, batch.next_action), self.TW, self.Tb)
            q_next = np.where(_f32(batch.has_next_action) > 0.5, q_continued, q_next)
        target = cost + (np.float32(1.0) - np.maximum(cost, _f32(batch.done))) * np.float32(c.gamma_safe) * q_next
        loss, risk_mean = risk_grad(_rows(_f32(batch.obs), batch.action), target.astype(np.float32), self.W, self.b,
                                    self.gW, self.gb, c.loss == "bce")
        self.opt.step()
        polyak(self.TW, self.Tb, self.W, self.b, c.tau)
        return {"safety/critic_loss": float(loss), "safety/risk_mean": float(risk_mean)}


class ExplicitRecoveryUpdate:
    """``RecoveryPolicy.update`` on numpy views of the actor's tensors and of the safety critic's."""

    def __init__(self, policy):
        linears = [m for m in policy.actor.net if isinstance(m, torch.nn.Linear)]
        two_hidden(linears, "recovery")
        self.policy = policy
        self.params = [t for m in linears for t in (m.weight, m.bias)]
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
        if not self.critic_params or self.critic_params[0] is not safety_critic.q.layers[0].weight \
                or self._where() != self._pointers:  # (another critic, or a tensor moved)
            self._bind(safety_critic)
        risk = recovery_grad(self.R, self.gR, self.W, self.b, _f32(batch.obs))
        self.opt.step()
        return {"recovery/risk": float(risk)}
