"""SAC's update with its gradients written out, in two compiled calls (``agent.sac_update: explicit``).

The same update as ``SAC.update`` under autograd, in the same order and on the same tensors: the
gradients of the same losses go into the parameters' ``.grad``, torch's Adam step runs on the same
optimizers' state (compiled here: ``adam_step``), and the same two draws of ``torch.randn`` give the
actions' noise. So checkpoints, ``act`` and the other implementation see every step, and the two differ
by float rounding only (``test_sac_explicit`` bounds it: 2e-7 on the parameters after each step from
the same state, 2e-6 after the first). What is faster: no autograd graph, the element-wise
passes fused into loops, and the actor's two forwards (on s' for the target, on s for its loss, both
before its step) run as one product of 2B rows; and the actor loss's backward through min(Q1, Q2) runs
each critic member on the rows where it is the minimum only, where autograd multiplies the other rows'
zeros too: 15 products of B x 256 x 256 where autograd has 16; and the Adam steps run in one
vectorized loop each, without torch's dispatch. The products run in the BLAS that numba
calls (scipy's OpenBLAS), at torch's rate here; the pieces are ``explicit_mlp``'s. Two hidden layers (the
paper's 256-256); other shapes take ``sac_update: autograd``. ``docs/training_speed.md`` has the measurements.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np
import torch

from bresa_agent.explicit_mlp import (JIT, Adam, grad_action, grad_views, member_backward, member_forward, mlp_backward,
                                       mlp_forward, polyak, two_hidden, views, where)
from bresa_agent.networks import LOG_STD_MAX, LOG_STD_MIN
HALF_LOG_2PI, LOG2 = 0.5 * math.log(2.0 * math.pi), math.log(2.0)


@nb.njit(**JIT)
def _squashed(out, eps, act_dim):
    """The squashed Gaussian at the actor head's rows ``out`` (B, 2 act_dim) and noise ``eps``: (a, u,
    std, tanh of the raw log-std, log pi(a)), as ``SquashedGaussianActor.sample``."""
    n = out.shape[0]
    a, u = np.empty((n, act_dim), np.float32), np.empty((n, act_dim), np.float32)
    std, t = np.empty((n, act_dim), np.float32), np.empty((n, act_dim), np.float32)
    logp = np.empty(n, np.float32)
    for i in range(n):
        acc = 0.0
        for j in range(act_dim):
            tj = math.tanh(out[i, act_dim + j])
            log_std = LOG_STD_MIN + 0.5 * (LOG_STD_MAX - LOG_STD_MIN) * (tj + 1.0)
            s = math.exp(log_std)
            e = eps[i, j]
            uj = out[i, j] + s * e
            x = -2.0 * uj
            softplus = x if x > 20.0 else math.log1p(math.exp(x))  # torch's softplus threshold
            acc += -0.5 * e * e - log_std - HALF_LOG_2PI - 2.0 * (LOG2 - uj - softplus)
            a[i, j], u[i, j], std[i, j], t[i, j] = math.tanh(uj), uj, s, tj
        logp[i] = acc
    return a, u, std, t, logp


@nb.njit(**JIT)
def _critic_grad(x, target, W, b, gW, gb):
    """Both members' squared-error loss to ``target`` (the sum over members of the mean over rows) and
    its gradient into ``gW``/``gb``."""
    n = x.shape[0]
    loss = 0.0
    for k in range(W[0].shape[0]):
        z1, z2, q = member_forward(x, W, b, k)
        dq = np.empty((n, 1), np.float32)
        s = 0.0
        for i in range(n):
            e = q[i] - target[i]
            s += e * e
            dq[i, 0] = 2.0 * e / n
        loss += s / n
        member_backward(x, z1, z2, dq, W, gW, gb, k)
    return loss


@nb.njit(**JIT)
def critic_grad(A, W, b, gW, gb, TW, Tb, alpha, obs, act, rew, nobs, terminal, eps_next, eps, gamma,
                reward_scale, scratch):
    """The critics' loss to the soft Bellman target and its gradient (``SAC.update``'s first half). ``A``
    the actor's (weight (out, in), bias) x 3 as nn.Linear holds them, ``W``/``b`` the twin critics'
    (n, in, out)/(n, 1, out) per layer, ``TW``/``Tb`` their targets. The actor's forward at s and s' runs
    here as one product; ``scratch`` keeps its s rows for ``actor_grad``: (h1, h2, head)."""
    n, obs_dim = obs.shape
    act_dim = act.shape[1]
    s2 = np.empty((2 * n, obs_dim), np.float32)  # the actor, not yet stepped, at s' and s at once
    s2[:n], s2[n:] = nobs, obs
    h1, h2, out = mlp_forward(A, s2)
    scratch[0][:] = h1[n:]
    scratch[1][:] = h2[n:]
    scratch[2][:] = out[n:]
    next_a, _, _, _, next_logp = _squashed(out[:n], eps_next, act_dim)
    x = np.empty((n, obs_dim + act_dim), np.float32)
    x[:, :obs_dim], x[:, obs_dim:] = nobs, next_a
    q_next = np.minimum(member_forward(x, TW, Tb, 0)[2], member_forward(x, TW, Tb, 1)[2])
    target = np.empty(n, np.float32)
    for i in range(n):
        target[i] = reward_scale * rew[i] + (1.0 - terminal[i]) * gamma * (q_next[i] - alpha * next_logp[i])
    x[:, :obs_dim], x[:, obs_dim:] = obs, act
    return _critic_grad(x, target, W, b, gW, gb)


@nb.njit(**JIT)
def actor_grad(A, gA, W, b, alpha, obs, eps, scratch):
    """The actor's loss mean(alpha log pi(a|s) - min Q(s, a)), a ~ pi(s), and its gradient into ``gA``, the
    critics fixed (``SAC.update``'s second half); returns (loss, log pi)."""
    n, obs_dim = obs.shape
    act_dim = eps.shape[1]
    h1, h2 = scratch[0], scratch[1]
    a, u, std, tanh_raw, logp = _squashed(scratch[2], eps, act_dim)
    x = np.empty((n, obs_dim + act_dim), np.float32)
    x[:, :obs_dim], x[:, obs_dim:] = obs, a
    da, q_pi = grad_action(x, W, b, obs_dim, False)
    dout = np.empty((n, 2 * act_dim), np.float32)
    actor_loss = 0.0
    for i in range(n):
        actor_loss += (alpha * logp[i] - q_pi[i]) / n
        for j in range(act_dim):
            # d/du of the loss: through a = tanh(u), and alpha/n times that of the tanh correction in log pi
            du = da[i, j] * (1.0 - a[i, j] * a[i, j]) + alpha / n * (2.0 - 4.0 / (1.0 + math.exp(2.0 * u[i, j])))
            d_log_std = -alpha / n + du * std[i, j] * eps[i, j]
            dout[i, j] = du
            dout[i, act_dim + j] = d_log_std * 0.5 * (LOG_STD_MAX - LOG_STD_MIN) * (1.0 - tanh_raw[i, j] ** 2)
    mlp_backward(A, gA, obs, h1, h2, dout)
    return actor_loss, logp


class ExplicitUpdate:
    """``SAC.update`` for a ``SAC`` with two hidden layers, on numpy views of its tensors."""

    def __init__(self, sac):
        actor = [m for m in (*sac.actor.trunk, sac.actor.head) if isinstance(m, torch.nn.Linear)]
        two_hidden(actor, "SAC")
        self.sac = sac
        self.actor = [t for m in actor for t in (m.weight, m.bias)]
        self.critic = [p for layer in sac.critic.layers for p in (layer.weight, layer.bias)]
        self.targets = [p for layer in sac.critic_target.layers for p in (layer.weight, layer.bias)]
        self.alpha_grad = np.zeros(1, np.float32)
        self.scratch: tuple[np.ndarray, ...] = ()
        self._pointers: tuple[int, ...] = ()  # bound at the first update, when the optimizers' state is made

    def _optimizers(self) -> list[Adam]:
        sac = self.sac
        return [Adam(sac.critic_opt), Adam(sac.actor_opt),
                *([Adam(sac.alpha_opt, (self.alpha_grad,))] if sac.alpha_opt is not None else [])]

    def _bind(self) -> None:
        """The numpy views (no copies) of the parameters, their ``.grad`` (made here where missing), the
        target critics and the optimizers' state: made again where a tensor has moved (a copied SAC, a
        ``.grad`` set to None, a loaded ``state_dict``)."""
        self.A, self.gA = views(self.actor), grad_views(self.actor)
        self.W, self.b = views(self.critic[0::2]), views(self.critic[1::2])
        self.gW, self.gb = grad_views(self.critic[0::2]), grad_views(self.critic[1::2])
        self.TW, self.Tb = views(self.targets[0::2]), views(self.targets[1::2])
        self.opts = self._optimizers()
        for opt in self.opts:
            opt.bind()
        self._pointers = self._where()

    def _where(self) -> tuple[int, ...]:
        sac = self.sac
        return where((*self.actor, *self.critic, *self.targets, sac.log_alpha), (*self.actor, *self.critic),
                     (sac.critic_opt, sac.actor_opt, sac.alpha_opt))

    def __call__(self, batch) -> dict[str, float]:
        sac = self.sac
        if self._where() != self._pointers:
            self._bind()
        n, act_dim = batch.action.shape
        if not self.scratch or self.scratch[0].shape[0] != n:
            self.scratch = (np.empty((n, self.A[0].shape[0]), np.float32),  # the actor's layers at s
                            np.empty((n, self.A[2].shape[0]), np.float32), np.empty((n, 2 * act_dim), np.float32))
        eps_next, eps = torch.randn(n, act_dim).numpy(), torch.randn(n, act_dim).numpy()  # autograd's two draws
        terminal = torch.maximum(batch.done, batch.cost) if sac.terminal_on_violation else batch.done
        f32 = lambda x: np.ascontiguousarray(x.numpy(), np.float32)  # noqa: E731 (no copy where it is one)
        obs, alpha = f32(batch.obs), float(sac.log_alpha.detach().exp())
        critic_loss = critic_grad(self.A, self.W, self.b, self.gW, self.gb, self.TW, self.Tb, alpha, obs,
                                  f32(batch.action), f32(batch.reward), f32(batch.next_obs), f32(terminal),
                                  eps_next, eps, sac.gamma, sac.reward_scale, self.scratch)
        self.opts[0].step()
        actor_loss, logp = actor_grad(self.A, self.gA, self.W, self.b, alpha, obs, eps, self.scratch)
        self.opts[1].step()
        out = {"sac/critic_loss": float(critic_loss), "sac/actor_loss": float(actor_loss), "sac/alpha": alpha}
        if sac.alpha_opt is not None:
            mean_logp = float(logp.mean())
            self.alpha_grad[0] = -(mean_logp + sac.target_entropy)  # d/d log_alpha of -log_alpha (log pi + H)
            self.opts[2].step()
            out["sac/entropy"] = -mean_logp
        polyak(self.TW, self.Tb, self.W, self.b, sac.tau)
        return out
