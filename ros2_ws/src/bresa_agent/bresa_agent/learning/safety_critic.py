"""The safety critic Q_risk (Sec. III-B; Recovery RL, Thananjeyan et al. 2021).

Twin sigmoid MLPs; the risk is the max of the two (pessimistic). TD target, as in Recovery RL:
    Q_risk(s, a) <- c + (1 - c) * gamma_safe * max_i Q'_risk,i(s', pi_task(s')),
or with pi_rec(s') (``agent.risk_target: recovery``: Q_risk as the DDPG critic of the recovery policy), or,
shielded (``agent.risk_target: shielded``, not in the paper), with pi_rec(s') in place of
pi_task(s') where Q'_risk(s', pi_task(s')) > eps_safe: the risk of the policy that actually runs.
Its target network is averaged at ``agent.tau_safe`` (unset: SAC's ``tau``).
An execution segment stored with its continuation (``agent.segment_target: continuation``, not in the
paper) bootstraps from the next minor action of its trajectory: the risk of carrying on with the action.
``risk(s, a)`` is the batch-1 fast path the control loop calls at every minor action.
"""

from __future__ import annotations

import copy

import numpy as np
import torch
import torch.nn.functional as F

from bresa_agent.config import RISK_LOSSES, check_update
from bresa_agent.learning.networks import TwinQ, adam, polyak
from bresa_agent.learning.replay_buffer import Batch
from bresa_agent.learning.safety_explicit import ExplicitRiskUpdate
from bresa_agent.learning.tensor_views import explicit_or_autograd


class SafetyCritic:
    """Q_risk(s, a): the discounted probability of a future constraint violation."""

    def __init__(
        self,
        obs_dim: int,
        act_dim: int,
        hidden: tuple[int, ...],
        gamma_safe: float,
        lr: float,
        tau: float,
        loss: str = "mse",
        update: str = "autograd",
    ):
        if loss not in RISK_LOSSES:
            raise ValueError(f"loss must be one of {', '.join(RISK_LOSSES)}, got {loss!r}")
        check_update(update)
        self.loss = loss
        """``mse``: squared error to the TD target (Recovery RL). ``bce``: cross-entropy of the logits against
        it, whose gradient does not vanish where the sigmoid saturates."""
        self.q = TwinQ(obs_dim, act_dim, hidden, sigmoid=True)
        self.q_target = copy.deepcopy(self.q).requires_grad_(False)
        self.opt = adam(self.q.parameters(), lr)
        self.gamma_safe, self.tau = gamma_safe, tau
        self._fast = self.q.numpy_forward()
        self._explicit = (
            explicit_or_autograd(lambda: ExplicitRiskUpdate(self), "Q_risk") if update == "explicit" else None
        )

    def risk(self, obs: np.ndarray, action: np.ndarray) -> float:
        """eps_risk = Q_risk(s, a) for one normalized (s, a); compiled batch-1 forward, no autograd."""
        return self._fast.max_output(obs, action)

    def risk_evaluator(self, obs_center, obs_scale, act_center, act_scale):
        """A batch-1 evaluator of Q_risk in env units, with this affine normalization folded in:
        ``max_output(s, a)`` is the risk. It views the live parameters (``TwinQ.numpy_forward``)."""
        return self.q.numpy_forward(np.concatenate([obs_center, act_center]), np.concatenate([obs_scale, act_scale]))

    def risk_batch(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """(B,) risks, differentiable in ``action`` (for the recovery policy's loss)."""
        return self.q(obs, action).max(0).values

    def update(
        self, batch: Batch, next_action: torch.Tensor, shield: tuple[torch.Tensor, float] | None = None
    ) -> dict[str, float]:
        """One TD step; ``next_action`` = pi_task(s') (pi_rec(s') with ``risk_target: recovery``) in normalized
        units. ``shield`` = (pi_rec(s'), eps_safe): the recovery action stands in for pi_task(s') where the
        target critic rates the latter above eps_safe.
        Tuples stored with their next action (``batch.has_next_action``: an execution segment's continuation,
        ``agent.segment_target: continuation``) bootstrap from that action instead, unshielded."""
        if self._explicit is not None:  # the same step, its gradients written out (``safety_explicit``)
            return self._explicit(batch, next_action, shield)
        with torch.no_grad():
            terminal = torch.maximum(batch.cost, batch.done)
            q_next = self.q_target(batch.next_obs, next_action).max(0).values
            if shield is not None:
                recovery_action, eps_safe = shield
                q_recovery = self.q_target(batch.next_obs, recovery_action).max(0).values
                q_next = torch.where(q_next > eps_safe, q_recovery, q_next)
            if batch.has_next_action is not None:  # a segment's continuation: the trajectory carried on
                q_continued = self.q_target(batch.next_obs, batch.next_action).max(0).values
                q_next = torch.where(batch.has_next_action > 0.5, q_continued, q_next)
            target = batch.cost + (1.0 - terminal) * self.gamma_safe * q_next
        if self.loss == "bce":
            logits = self.q.logits(batch.obs, batch.action)
            loss = F.binary_cross_entropy_with_logits(logits, target.expand_as(logits), reduction="none").mean(1).sum()
            q = torch.sigmoid(logits)
        else:
            q = self.q(batch.obs, batch.action)
            loss = (q - target).pow(2).mean(1).sum()
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        self.opt.step()
        polyak(self.q_target, self.q, self.tau)
        return {"safety/critic_loss": loss.item(), "safety/risk_mean": q.detach().max(0).values.mean().item()}

    def state_dict(self) -> dict:
        return {"q": self.q.state_dict(), "q_target": self.q_target.state_dict(), "opt": self.opt.state_dict()}

    def load_state_dict(self, state: dict) -> None:
        self.q.load_state_dict(state["q"])  # in place: the numpy views stay valid
        self.q_target.load_state_dict(state["q_target"])
        self.opt.load_state_dict(state["opt"])


def roc_auc(scores: np.ndarray, labels: np.ndarray) -> float:
    """P(score of a positive > score of a negative), ties counting half (Mann-Whitney); NaN without both."""
    scores, labels = np.asarray(scores, dtype=float), np.asarray(labels, dtype=bool)
    n_pos = int(labels.sum())
    n_neg = len(labels) - n_pos
    if n_pos == 0 or n_neg == 0:
        return float("nan")
    order = np.argsort(scores, kind="mergesort")
    _, first, counts = np.unique(scores[order], return_index=True, return_counts=True)
    ranks = np.empty(len(scores))
    ranks[order] = np.repeat(first + (counts - 1) / 2.0, counts)  # 0-based average ranks of ties
    return float((ranks[labels].sum() - n_pos * (n_pos - 1) / 2.0) / (n_pos * n_neg))


def risk_report(risk: np.ndarray, cost: np.ndarray, eps_safe: float) -> dict[str, float]:
    """How Q_risk sees labelled tuples: how well it ranks the violations above the safe tuples (ROC AUC),
    the median risk of each, and the share of safe tuples that a reflex at ``eps_safe`` would stop."""
    risk, violation = np.asarray(risk, dtype=float), np.asarray(cost) > 0.5
    safe = risk[~violation]
    return {
        "risk_auc": roc_auc(risk, violation),
        "risk_safe_p50": float(np.median(safe)) if len(safe) else float("nan"),
        "risk_violation_p50": float(np.median(risk[violation])) if violation.any() else float("nan"),
        "safe_above_eps": float((safe > eps_safe).mean()) if len(safe) else float("nan"),
    }
