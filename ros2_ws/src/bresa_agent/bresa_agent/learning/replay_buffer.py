"""One replay buffer and one Transition type, shared by SAC, DDPG and the safety critic.

The cost c is stored beside the reward (safety-gymnasium's convention). ``done`` is the task's
terminal flag (success); the safety critic's terminal is ``cost or done``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import torch


class Transition(NamedTuple):
    """(obs, action, reward, cost, next_obs, done); arrays have a leading batch axis when batched."""

    obs: np.ndarray
    action: np.ndarray
    reward: np.ndarray
    cost: np.ndarray
    next_obs: np.ndarray
    done: np.ndarray


class Batch(NamedTuple):
    """A sampled minibatch as float32 tensors: obs (B, O), action (B, A), the rest (B,)."""

    obs: torch.Tensor
    action: torch.Tensor
    reward: torch.Tensor
    cost: torch.Tensor
    next_obs: torch.Tensor
    done: torch.Tensor
    next_action: torch.Tensor | None = None
    """(B, A): the action that followed at next_obs, where ``has_next_action``; None if no tuple stored one."""
    has_next_action: torch.Tensor | None = None
    """(B,) 1 where ``next_action`` holds the stored next action."""


class ReplayBuffer:
    """A ring buffer of transitions, with sampling that can keep a share of violations in each batch."""

    def __init__(self, obs_dim: int, act_dim: int, capacity: int):
        self.capacity = int(capacity)
        self.obs = np.zeros((self.capacity, obs_dim), np.float32)
        self.action = np.zeros((self.capacity, act_dim), np.float32)
        self.reward = np.zeros(self.capacity, np.float32)
        self.cost = np.zeros(self.capacity, np.float32)
        self.next_obs = np.zeros((self.capacity, obs_dim), np.float32)
        self.done = np.zeros(self.capacity, np.float32)
        self.size = 0
        self.pos = 0
        self._violations: np.ndarray | None = np.zeros(0, np.int64)
        self._act_dim = act_dim
        self.next_action: np.ndarray | None = None
        """(capacity, A), allocated with the first transition stored with its next action (``add``)."""
        self.has_next_action: np.ndarray | None = None

    def __len__(self) -> int:
        return self.size

    def _fields(self) -> tuple[np.ndarray, ...]:
        return self.obs, self.action, self.reward, self.cost, self.next_obs, self.done

    def _allocate_next_action(self) -> None:
        self.next_action = np.zeros((self.capacity, self._act_dim), np.float32)
        self.has_next_action = np.zeros(self.capacity, np.float32)

    def add(self, t: Transition, next_action: np.ndarray | None = None) -> None:
        """Store ``t``; ``next_action``: the action that followed at t.next_obs (a segment's continuation)."""
        i = self.pos
        overwrites_violation = self.size == self.capacity and self.cost[i] > 0
        for array, value in zip(self._fields(), t):
            array[i] = value
        if next_action is not None and self.next_action is None:
            self._allocate_next_action()
        if self.next_action is not None:
            self.has_next_action[i] = next_action is not None
            if next_action is not None:
                self.next_action[i] = next_action
        if t.cost or overwrites_violation:
            self._violations = None
        self.pos = (self.pos + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def extend(self, t: Transition) -> None:
        """Add a batch of transitions (arrays with a leading axis)."""
        for k in range(len(t.reward)):
            self.add(Transition(*(field[k] for field in t)))

    def violations(self) -> np.ndarray:
        """Indices of the stored transitions with c = 1."""
        if self._violations is None:
            self._violations = np.flatnonzero(self.cost[: self.size] > 0)
        return self._violations

    def sample(self, batch_size: int, rng: np.random.Generator, violation_share: float = 0.0) -> Batch:
        """A uniform minibatch in which at least ``violation_share`` are violations, when there are any."""
        idx = rng.integers(0, self.size, batch_size)
        if violation_share > 0.0:
            violations = self.violations()
            n = int(round(violation_share * batch_size))
            if len(violations) and n:
                idx[:n] = violations[rng.integers(0, len(violations), n)]
        extra = () if self.next_action is None else (self.next_action, self.has_next_action)
        return Batch(*(torch.from_numpy(array[idx]) for array in (*self._fields(), *extra)))

    def state_dict(self) -> dict[str, np.ndarray | int]:
        n = self.size
        return {
            "obs": self.obs[:n].copy(),
            "action": self.action[:n].copy(),
            "reward": self.reward[:n].copy(),
            "cost": self.cost[:n].copy(),
            "next_obs": self.next_obs[:n].copy(),
            "done": self.done[:n].copy(),
            "pos": self.pos,
            **(
                {}
                if self.next_action is None
                else {"next_action": self.next_action[:n].copy(), "has_next_action": self.has_next_action[:n].copy()}
            ),
        }

    def load_state_dict(self, state: dict[str, np.ndarray | int]) -> None:
        n = len(state["reward"])
        if n > self.capacity:
            raise ValueError(f"checkpoint holds {n} transitions, more than the capacity {self.capacity}")
        pos = int(state["pos"])
        # a full buffer that wrapped at ``pos``, into a larger one: oldest first, so that the next rows
        # go after the newest instead of over the oldest live ones
        rows = (np.arange(n) + pos) % n if n < self.capacity and pos != n else slice(None)
        for name in ("obs", "action", "reward", "cost", "next_obs", "done"):
            getattr(self, name)[:n] = state[name][rows]
        if "next_action" in state:
            self._allocate_next_action()
            self.next_action[:n] = state["next_action"][rows]
            self.has_next_action[:n] = state["has_next_action"][rows]
        else:
            self.next_action = self.has_next_action = None
        self.size, self.pos = n, n if n < self.capacity else pos % self.capacity
        self._violations = None
