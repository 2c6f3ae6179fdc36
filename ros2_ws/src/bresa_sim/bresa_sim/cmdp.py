"""A Gymnasium CMDP env whose ``step`` runs Bresa's control loop.

``step(a)`` runs the whole control loop, so Gymnasium tools (SB3) use the env unchanged. The reflex
is an attribute of the env, not an argument of ``step``: ``env.unwrapped.set_reflex(Reflex(...))``
makes the same loop check every minor action (Algorithm 1) until ``set_reflex(None)``, through any
wrapper a user puts around it, since a wrapper passes ``step(a)`` on as it is. The cost c is returned
beside the reward, in ``info["cost"]``, as in safety-gymnasium.
"""

from __future__ import annotations

import abc
import dataclasses
from typing import Any

import gymnasium as gym
import numpy as np

from bresa_core.control_loop import ActionOutcome, ControlLoop
from bresa_core.reflex import Reflex

REFLEX_ONLY = {"reflex_only": True}
"""``dataclasses.field`` metadata of an env config field that matters only with a reflex (what it is asked,
the minor action a_hat; what follows it, the hold), not how an action runs without one: data collected
without a reflex does not depend on it."""


OFF_BY_DEFAULT = {"off_by_default": True}
"""``dataclasses.field`` metadata of the fields of an env feature that is off at their defaults (added after
datasets had been cached): the cache key leaves such a field out at its default, so that data collected
at the defaults keep the key they had before the fields existed."""


REWARD_ONLY = {"reward_only": True}
"""``dataclasses.field`` metadata of an env config field that changes only the reward, added after datasets had
been cached (``violation_penalty``): the cache key leaves it out, since the offline tuples feed only Q_risk and
pi_rec, which read the constraint and never the reward (a cached dataset keeps the rewards of the run that
collected it). The reward fields that were in the key before it (the maze's progress reward, time penalty
and success bonus) stay in it, so that the datasets cached with them keep their keys."""


def collection_fields(config: Any) -> dict[str, Any]:
    """An env config's fields (``dataclasses.asdict``) that data collected without a reflex depends on:
    all but those marked ``REFLEX_ONLY`` or ``REWARD_ONLY``, and those marked ``OFF_BY_DEFAULT`` at their
    default (the offline dataset's cache key)."""
    left_out = {
        f.name
        for f in dataclasses.fields(config)
        if f.metadata.get("reflex_only")
        or f.metadata.get("reward_only")
        or (f.metadata.get("off_by_default") and getattr(config, f.name) == f.default)
    }
    return {k: v for k, v in dataclasses.asdict(config).items() if k not in left_out}


class EpisodeNotStarted(RuntimeError):
    """``reset`` could not start an episode (the node graph's env: its nodes did not come back). Nothing
    of the episode ran, so a trainer can checkpoint the run as it stands before letting it through."""


class ReflexSetting:
    """The reflex and the recovery label of the next decisions, set on the env (``env.unwrapped``) and
    read by its ``step``: the training loop and a user's Gymnasium wrappers see the same ``step(a)``."""

    reflex: Reflex | None = None
    """Bresa's check of every minor action against Q_risk (Algorithm 1, lines 9-12); None: none (the
    baseline's control loop, and a plain Gymnasium user's)."""
    recovery: bool = False
    """The next actions are pi_rec's (the node graph labels its message so; in-process nothing changes)."""

    def set_reflex(self, reflex: Reflex | None) -> None:
        """The reflex of the steps from now on; None turns it off."""
        if reflex is not None and not callable(getattr(reflex, "check", None)):
            raise TypeError(
                f"reflex must be a bresa_core.reflex.Reflex (or have its check(state, "
                f"minor_action)) or None, got {type(reflex).__name__}"
            )
        self.reflex = reflex

    def set_recovery(self, recovery: bool) -> None:
        """Whether the actions from now on are the recovery policy's."""
        self.recovery = bool(recovery)


class ReflexiveEnv(ReflexSetting, gym.Env, abc.ABC):
    """Base class: subclasses give the plant hooks (see ``bresa_core.control_loop.Plant``)."""

    horizon: int
    control_loop: ControlLoop
    action_fields: tuple[str, ...]
    """Names of the action's components, in order (logs and CSV headers)."""
    force_in_state: slice | None = None
    """Where the state holds the F/T sensor's contact force (N, world axes) that the constraint checks;
    None: the task has no force (a recorded episode's trajectory carries it where there is one)."""

    def __init__(self) -> None:
        self.decisions = 0
        self.last_outcome: ActionOutcome | None = None
        """The full outcome of the last decision (risks, positions), for the decision loop."""

    # -- to be given by the task ------------------------------------------------------------
    @abc.abstractmethod
    def reward(self, action: np.ndarray, outcome: ActionOutcome) -> float:
        """R(s, a) after the decision (Algorithm 1, line 17)."""

    @abc.abstractmethod
    def state(self) -> np.ndarray:
        """The current state s."""

    @abc.abstractmethod
    def position(self) -> np.ndarray:
        """The position p whose change is the executed action."""

    def check_action(self, action: np.ndarray) -> np.ndarray:
        """The action as a float array; ValueError naming the value when it is out of bounds or not finite."""
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        space = self.action_space
        if a.shape != space.shape:
            raise ValueError(f"action must have shape {space.shape}, got {a.shape}: {a.tolist()}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action must be finite, got {a.tolist()}")
        tol = 1e-6 * np.maximum(1.0, np.abs(space.high))
        if np.any(a < space.low - tol) or np.any(a > space.high + tol):
            raise ValueError(f"action {a.tolist()} is outside the bounds [{space.low.tolist()}, {space.high.tolist()}]")
        return np.clip(a, space.low, space.high)

    # -- Gymnasium API ------------------------------------------------------------------------
    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """One decision: the control loop over ``action``; with ``self.reflex`` (``set_reflex``), Bresa's
        per-minor-action check."""
        a = self.check_action(action)
        outcome = self.control_loop.run_action(a, self.reflex)
        self.decisions += 1
        reward = self.reward(a, outcome)
        terminated = outcome.done or outcome.error is not None  # an unstable simulation ends the episode
        truncated = not terminated and self.decisions >= self.horizon
        info = {
            "cost": float(outcome.cost),
            "success": outcome.success,
            "violation": outcome.cost,
            "reflex": outcome.reflex,
            "reason": outcome.reason.value,
            "executed_action": outcome.executed_action.copy(),
            "minor_steps": outcome.minor_steps,
            "error": outcome.error,
        }
        self.last_outcome = outcome
        return self.state().astype(np.float32), float(reward), terminated, truncated, info
