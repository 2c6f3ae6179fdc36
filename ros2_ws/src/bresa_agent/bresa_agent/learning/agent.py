"""The Bresa agent: task policy, recovery policy and safety critic over one normalization.

Observations and actions are stored and learned in normalized units (each coordinate scaled to
[-1, 1] by the env's bounds); the methods here take and return env units.
"""

from __future__ import annotations

import numpy as np
import torch

from bresa_agent import worker_sigint
from bresa_agent.config import AgentConfig
from bresa_agent.learning.ddpg import RecoveryPolicy
from bresa_agent.learning.replay_buffer import ReplayBuffer, Transition
from bresa_agent.learning.sac import SAC
from bresa_agent.learning.safety_critic import SafetyCritic, risk_report


class Normalizer:
    """Affine maps env units <-> [-1, 1] from the observation box and the action box."""

    def __init__(self, obs_low, obs_high, act_low, act_high):
        self.obs_center = (np.asarray(obs_high, np.float64) + obs_low) / 2.0
        self.obs_scale = (np.asarray(obs_high, np.float64) - obs_low) / 2.0
        self.act_center = (np.asarray(act_high, np.float64) + act_low) / 2.0
        self.act_scale = (np.asarray(act_high, np.float64) - act_low) / 2.0

    def obs(self, o: np.ndarray) -> np.ndarray:
        return (o - self.obs_center) / self.obs_scale

    def action(self, a: np.ndarray) -> np.ndarray:
        return (a - self.act_center) / self.act_scale

    def env_action(self, a_norm: np.ndarray) -> np.ndarray:
        return a_norm * self.act_scale + self.act_center


class Agent:
    """pi_task (SAC), pi_recovery (DDPG on Q_risk) and Q_risk with their replay buffers.

    ``task_buffer`` holds the online transitions (SAC); ``safety_buffer`` holds the offline data and
    the online transitions (Q_risk and pi_rec), as in Recovery RL.
    """

    def __init__(
        self, config: AgentConfig, normalizer: Normalizer, obs_dim: int, act_dim: int, rng: np.random.Generator
    ):
        self.config, self.norm, self.rng = config, normalizer, rng
        c = config
        self.task_policy = SAC(
            obs_dim,
            act_dim,
            c.hidden,
            c.gamma_task,
            c.lr,
            c.tau,
            c.alpha,
            c.auto_alpha,
            c.reward_scale,
            c.terminal_on_violation,
            c.sac_update,
        )
        self.safety_critic = SafetyCritic(
            obs_dim, act_dim, c.hidden, c.gamma_safe, c.safety_lr, c.safety_tau, c.risk_loss, c.safety_update
        )
        self._risk = self.safety_critic.risk_evaluator(
            normalizer.obs_center, normalizer.obs_scale, normalizer.act_center, normalizer.act_scale
        )
        self.recovery_policy = RecoveryPolicy(
            obs_dim, act_dim, c.hidden, c.safety_lr, c.recovery_noise, c.safety_update
        )
        self.task_buffer = ReplayBuffer(obs_dim, act_dim, c.buffer_size)
        self.safety_buffer = ReplayBuffer(obs_dim, act_dim, c.buffer_size)
        self.updates = 0

    # -- acting (env units) -------------------------------------------------------------------
    def task_action(self, obs: np.ndarray, deterministic: bool = False) -> np.ndarray:
        return self.norm.env_action(self.task_policy.act(self.norm.obs(obs), deterministic))

    def recovery_action(self, obs: np.ndarray, explore: bool = True) -> np.ndarray:
        return self.norm.env_action(self.recovery_policy.act(self.norm.obs(obs), self.rng if explore else None))

    def risk(self, obs: np.ndarray, action: np.ndarray) -> float:
        """eps_risk = Q_risk(s, a) in env units: the reflex's critic."""
        return self._risk.max_output(obs, action)  # the normalization is folded into the compiled forward

    # -- learning -------------------------------------------------------------------------------
    def normalized(self, t: Transition) -> Transition:
        """The transition (or a batch of them) in normalized units."""
        return Transition(
            self.norm.obs(t.obs), self.norm.action(t.action), t.reward, t.cost, self.norm.obs(t.next_obs), t.done
        )

    def observe(self, t: Transition, task_action: np.ndarray | None = None) -> None:
        """Store one online transition (env units) in both buffers; the task policy's with ``task_action``
        in place of ``t.action`` where given (``agent.task_action=intended``)."""
        n = self.normalized(t)
        self.task_buffer.add(n if task_action is None else n._replace(action=self.norm.action(task_action)))
        self.safety_buffer.add(n)

    def observe_safety(self, t: Transition, next_action: np.ndarray | None = None) -> None:
        """Store one online transition (env units) for Q_risk and pi_rec only (an action's segment), with the
        action that followed it (env units) when given: Q_risk's target then bootstraps from that action."""
        self.safety_buffer.add(self.normalized(t), None if next_action is None else self.norm.action(next_action))

    def add_offline(self, data: Transition) -> None:
        """Offline tuples (arrays, env units) go to the safety buffer only."""
        self.safety_buffer.extend(self.normalized(data))

    def update_safety(self) -> dict[str, float]:
        """One TD step of Q_risk (target with pi_task(s'), pi_rec(s'), or pi_task(s') shielded by pi_rec(s'),
        per ``risk_target``), then one DDPG step of pi_rec."""
        c = self.config
        batch = self.safety_buffer.sample(c.batch_size, self.rng, c.violation_share)
        with torch.no_grad():
            shield = None
            if c.risk_target == "recovery":  # pi_rec(s'): Q_risk as the DDPG critic of the recovery policy
                next_action = self.recovery_policy.actor(batch.next_obs)
            else:
                next_action, _ = self.task_policy.actor.sample(batch.next_obs)
                if c.risk_target == "shielded":
                    shield = (self.recovery_policy.actor(batch.next_obs), c.eps_safe)
        info = self.safety_critic.update(batch, next_action, shield)
        info.update(self.recovery_policy.update(batch, self.safety_critic))
        return info

    def pretrain(self, steps: int) -> dict[str, float]:
        """Offline pretraining of Q_risk and pi_rec (Sec. III-B)."""
        info: dict[str, float] = {}
        for _ in range(steps):
            worker_sigint.safe_point()  # a Ctrl-C stops a job between two steps
            info = self.update_safety()
        return info

    @torch.no_grad()
    def risk_report(self, data: Transition, chunk: int = 8192) -> dict[str, float]:
        """``safety_critic.risk_report`` of Q_risk on labelled tuples (env units), e.g. the offline data."""
        n = self.normalized(data)
        risks = [
            self.safety_critic.risk_batch(
                torch.as_tensor(n.obs[i : i + chunk], dtype=torch.float32),
                torch.as_tensor(n.action[i : i + chunk], dtype=torch.float32),
            ).numpy()
            for i in range(0, len(n.obs), chunk)
        ]
        return risk_report(np.concatenate(risks) if risks else np.zeros(0), data.cost, self.config.eps_safe)

    def update(self) -> dict[str, float]:
        """Algorithm 1, line 18: train pi_task, pi_recovery and Q_risk (once the buffer has enough data)."""
        c = self.config
        if len(self.task_buffer) < max(c.learning_starts, 1):
            return {}
        info = self.task_policy.update(self.task_buffer.sample(c.batch_size, self.rng))
        info.update(self.update_safety())
        self.updates += 1
        return info

    def state_dict(self) -> dict:
        return {
            "task_policy": self.task_policy.state_dict(),
            "safety_critic": self.safety_critic.state_dict(),
            "recovery_policy": self.recovery_policy.state_dict(),
            "task_buffer": self.task_buffer.state_dict(),
            "safety_buffer": self.safety_buffer.state_dict(),
            "updates": self.updates,
        }

    def load_state_dict(self, state: dict) -> None:
        self.task_policy.load_state_dict(state["task_policy"])
        self.safety_critic.load_state_dict(state["safety_critic"])
        self.recovery_policy.load_state_dict(state["recovery_policy"])
        self.task_buffer.load_state_dict(state["task_buffer"])
        self.safety_buffer.load_state_dict(state["safety_buffer"])
        self.updates = int(state["updates"])
