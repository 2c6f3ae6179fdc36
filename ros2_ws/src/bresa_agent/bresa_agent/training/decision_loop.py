"""The decision loop of Algorithm 1 (Bresa) and of Eq. (1) (the baseline), written once.

Bresa: a = pi_rec(s) after a reflex, else pi_task(s); the env's control loop checks every minor
action with Q_risk and breaks on a risk above eps_safe. Baseline: the critic checks pi_task(s) once
per decision; a risky action is replaced by pi_rec(s); the control loop runs without a reflex.
Either way the executed action a' (not the intended one) is stored for training (``agent.task_action``
changes what the task policy's buffer keeps).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from bresa_agent import worker_sigint
from bresa_agent.learning.agent import Agent
from bresa_agent.learning.replay_buffer import Transition
from bresa_core.reflex import Reflex, too_risky
from bresa_sim.cmdp import ReflexiveEnv


@dataclass(frozen=True, eq=False)
class ViolatingDecision:
    """The decision whose execution violated the constraint: what ``violations.csv`` records of it."""

    index: int
    """Its number in the episode, from 1 (the episode's last: a violation ends it)."""
    start: np.ndarray
    """The position p it started from."""
    action: np.ndarray
    """The action it ran, the intended one (pi_task's, or pi_rec's), in the action space's bounds."""
    recovery: bool
    """pi_rec chose it (after a reflex for Bresa; for the baseline, in place of a risky pi_task action)."""
    end: np.ndarray
    """The position after the minor action that violated."""
    minor_steps: int
    """The minor actions it executed, the violating one included."""


@dataclass
class EpisodeStats:
    """One row of ``episodes.csv``, plus the trajectory when recorded."""

    episode: int
    ret: float = 0.0
    success: bool = False
    violation: bool = False
    decisions: int = 0
    reflexes: int = 0
    recoveries: int = 0
    error: str = ""
    """Why the episode ended early (an unstable simulation), empty otherwise."""
    trajectory: list[tuple[float, ...]] = field(default_factory=list)
    """Rows (x, y, risk, recovery, decision) after each executed minor action (when recorded), followed by
    the contact force (fx, fy, fz) where the task's state holds one (``env.force_in_state``: the maze)."""
    actions: list[tuple[float, ...]] = field(default_factory=list)
    """Rows (decision, x, y, *executed action, recovery, reflex) per decision (when recorded)."""
    update_s: float = 0.0
    """Wall seconds spent in the agent's updates (not a column: where a training's time goes)."""
    violating: ViolatingDecision | None = None
    """The decision that violated the constraint (None: none did; not a column: ``violations.csv``'s row)."""

    def row(self) -> dict[str, float | int | str]:
        return {
            "episode": self.episode,
            "return": round(self.ret, 6),
            "success": int(self.success),
            "violation": int(self.violation),
            "decisions": self.decisions,
            "reflexes": self.reflexes,
            "recoveries": self.recoveries,
            "error": self.error,
        }


def run_episode(
    env: ReflexiveEnv,
    agent: Agent,
    reflex: bool,
    eps_safe: float,
    episode: int,
    learn: bool = True,
    record: bool = False,
    deterministic: bool = False,
    losses: dict[str, list[float]] | None = None,
) -> EpisodeStats:
    """One episode of Bresa (``reflex=True``) or of the baseline (``reflex=False``).

    With ``learn`` each decision's transition is stored and the agent updated (Algorithm 1, line 18);
    the update metrics are appended to ``losses`` when given."""
    stats = EpisodeStats(episode)
    base = env.unwrapped  # the reflex is the env's setting, so a Gymnasium wrapper around it keeps it
    held = base.reflex, base.recovery
    base.set_reflex(Reflex(agent.risk, eps_safe) if reflex else None)
    try:
        return _run_episode(env, base, agent, reflex, eps_safe, stats, learn, record, deterministic, losses)
    finally:  # the env's own steps after the episode (offline data, a user's) run as before it
        base.set_reflex(held[0])
        base.set_recovery(held[1])


def _run_episode(
    env: ReflexiveEnv,
    base: ReflexiveEnv,
    agent: Agent,
    reflex: bool,
    eps_safe: float,
    stats: EpisodeStats,
    learn: bool,
    record: bool,
    deterministic: bool,
    losses: dict[str, list[float]] | None,
) -> EpisodeStats:
    """``run_episode``'s decisions, with ``base`` (``env.unwrapped``) holding the reflex."""
    base.control_loop.record = record
    base.control_loop.segment_every = agent.config.segment_every if learn else 0
    continuation = agent.config.segment_target == "continuation"  # segments stored with their next a_hat
    obs, _ = env.reset()
    reflexed = False
    while True:
        worker_sigint.safe_point()  # a Ctrl-C stops a job between two decisions (the episode is dropped)
        if reflex:  # Algorithm 1, line 5
            use_recovery, decision_risk = reflexed, None
            action = (
                agent.recovery_action(obs, explore=learn) if use_recovery else agent.task_action(obs, deterministic)
            )
        else:  # Eq. (1)
            proposed = agent.task_action(obs, deterministic)
            decision_risk = agent.risk(obs, proposed)
            use_recovery = too_risky(decision_risk, eps_safe)
            action = agent.recovery_action(obs, explore=learn) if use_recovery else proposed
        start = base.position().copy()
        base.set_recovery(use_recovery)
        next_obs, reward, terminated, truncated, info = env.step(action)
        outcome = base.last_outcome
        if info["error"]:  # the simulation went unstable: record it, store nothing, end the episode
            stats.error = info["error"]
            stats.decisions += 1
            return stats
        reflexed = outcome.reflex
        stats.decisions += 1
        if info["violation"]:  # (no RNG drawn: the record leaves the training as it was)
            space = base.action_space
            aimed = np.clip(np.asarray(action, dtype=np.float64).reshape(-1), space.low, space.high)
            end = base.position().copy()
            stats.violating = ViolatingDecision(stats.decisions, start, aimed, use_recovery, end, outcome.minor_steps)
        stats.ret += reward
        stats.reflexes += int(reflexed)
        stats.recoveries += int(use_recovery)
        if record:
            risks = outcome.risks if reflex else [decision_risk] * len(outcome.positions)
            force = getattr(base, "force_in_state", None)  # (the graph's env records no ticks)
            for k, p in enumerate(outcome.positions):
                row = (float(p[0]), float(p[1]), float(risks[k]), float(use_recovery), stats.decisions)
                if force is not None:
                    row += tuple(map(float, outcome.states[k][force]))
                stats.trajectory.append(row)
            stats.actions.append(
                (
                    stats.decisions,
                    float(start[0]),
                    float(start[1]),
                    *map(float, outcome.executed_action),
                    float(use_recovery),
                    float(reflexed),
                )
            )
        if learn:
            intended = agent.config.task_action == "intended" and not reflexed  # (else a', the paper's)
            agent.observe(
                Transition(obs, outcome.executed_action, reward, info["cost"], next_obs, float(info["success"])),
                action if intended else None,
            )
            for seg in outcome.segments:  # agent.segment_every > 0: the execution's segments, for Q_risk
                agent.observe_safety(
                    Transition(seg.state, seg.minor_action, 0.0, float(seg.cost), seg.next_state, float(seg.success)),
                    seg.next_minor_action if continuation else None,
                )
            t0 = time.perf_counter()
            metrics = agent.update()
            stats.update_s += time.perf_counter() - t0
            if losses is not None:
                for key, value in metrics.items():
                    losses.setdefault(key, []).append(value)
        obs = next_obs
        if terminated or truncated:
            stats.success, stats.violation = bool(info["success"]), bool(info["violation"])
            return stats
