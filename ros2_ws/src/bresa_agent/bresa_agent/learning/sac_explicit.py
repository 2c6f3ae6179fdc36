"""SAC's update with its gradients written out, in two compiled calls (``agent.sac_update: explicit``).

The same update as ``SAC.update`` under autograd, in the same order and on the same tensors: the
gradients of the same losses go into the parameters' ``.grad``, torch's Adam step runs on the same
optimizers' state (compiled: ``explicit_kernels.adam_step``), and the same two draws of ``torch.randn`` give the
actions' noise. So checkpoints, ``act`` and the other implementation see every step, and the two differ
by float rounding only (``test_sac_explicit`` bounds it: 2e-7 on the parameters after each step from
the same state, 2e-6 after the first). What is faster: no autograd graph, the element-wise
passes fused into loops, and the actor's two forwards (on s' for the target, on s for its loss, both
before its step) run as one product of 2B rows; and the actor loss's backward through min(Q1, Q2) runs
each critic member on the rows where it is the minimum only, where autograd multiplies the other rows'
zeros too: 15 products of B x 256 x 256 where autograd has 16; and the Adam steps run in one
vectorized loop each, without torch's dispatch. The products run in the BLAS that numba calls (scipy's
OpenBLAS), at torch's rate here; the kernels are in ``explicit_kernels``. Two hidden layers (the paper's
256-256); other shapes take ``sac_update: autograd``. ``docs/training_speed.md`` has the measurements.
"""

from __future__ import annotations

import numpy as np
import torch

from bresa_agent.learning.explicit_kernels import actor_grad, critic_grad, polyak
from bresa_agent.learning.networks import LOG_STD_MAX, LOG_STD_MIN
from bresa_agent.learning.tensor_views import Adam, f32, grad_views, layer_params, two_hidden, views, where


class ExplicitUpdate:
    """``SAC.update`` for a ``SAC`` with two hidden layers, on numpy views of its tensors."""

    def __init__(self, sac):
        actor = [m for m in (*sac.actor.trunk, sac.actor.head) if isinstance(m, torch.nn.Linear)]
        two_hidden(actor, "SAC")
        self.sac = sac
        self.actor = layer_params(actor)
        self.critic, self.targets = layer_params(sac.critic.layers), layer_params(sac.critic_target.layers)
        self.alpha_grad = np.zeros(1, np.float32)
        self.scratch: tuple[np.ndarray, ...] = ()
        self._pointers: tuple[int, ...] = ()  # bound at the first update, when the optimizers' state is made

    def _optimizers(self) -> list[Adam]:
        sac = self.sac
        return [
            Adam(sac.critic_opt),
            Adam(sac.actor_opt),
            *([Adam(sac.alpha_opt, (self.alpha_grad,))] if sac.alpha_opt is not None else []),
        ]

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
        return where(
            (*self.actor, *self.critic, *self.targets, sac.log_alpha),
            (*self.actor, *self.critic),
            (sac.critic_opt, sac.actor_opt, sac.alpha_opt),
        )

    def __call__(self, batch) -> dict[str, float]:
        sac = self.sac
        if self._where() != self._pointers:
            self._bind()
        n, act_dim = batch.action.shape
        if not self.scratch or self.scratch[0].shape[0] != n:
            self.scratch = (
                np.empty((n, self.A[0].shape[0]), np.float32),  # the actor's layers at s
                np.empty((n, self.A[2].shape[0]), np.float32),
                np.empty((n, 2 * act_dim), np.float32),
            )
        eps_next, eps = torch.randn(n, act_dim).numpy(), torch.randn(n, act_dim).numpy()  # autograd's two draws
        terminal = torch.maximum(batch.done, batch.cost) if sac.terminal_on_violation else batch.done
        obs, alpha = f32(batch.obs), float(sac.log_alpha.detach().exp())
        critic_loss = critic_grad(
            self.A,
            self.W,
            self.b,
            self.gW,
            self.gb,
            self.TW,
            self.Tb,
            alpha,
            obs,
            f32(batch.action),
            f32(batch.reward),
            f32(batch.next_obs),
            f32(terminal),
            eps_next,
            eps,
            sac.gamma,
            sac.reward_scale,
            self.scratch,
            LOG_STD_MIN,
            LOG_STD_MAX,
        )
        self.opts[0].step()
        actor_loss, logp = actor_grad(
            self.A, self.gA, self.W, self.b, alpha, obs, eps, self.scratch, LOG_STD_MIN, LOG_STD_MAX
        )
        self.opts[1].step()
        out = {"sac/critic_loss": float(critic_loss), "sac/actor_loss": float(actor_loss), "sac/alpha": alpha}
        if sac.alpha_opt is not None:
            mean_logp = float(logp.mean())
            self.alpha_grad[0] = -(mean_logp + sac.target_entropy)  # d/d log_alpha of -log_alpha (log pi + H)
            self.opts[2].step()
            out["sac/entropy"] = -mean_logp
        polyak(self.TW, self.Tb, self.W, self.b, sac.tau)
        return out
