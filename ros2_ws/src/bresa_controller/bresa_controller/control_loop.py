"""The control loop of Algorithm 1 (lines 7-16), written once for every task and host.

A plant offers the paper's two hooks: ``intermediate_action(a)`` yields the minor actions of a
high-level action (it keeps the trajectory memory and iteration index as a generator), and
``execute_action(a_hat)`` applies one, advancing the state and reporting the constraint and success.
The loop asks the reflex (when given) about each minor action *before* it runs and breaks on a risk
above eps_safe. The baseline (Eq. 1) runs the same loop without a reflex.
"""
from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Iterator, Protocol

import numpy as np

from bresa_controller.reflex import Reflex


class EndReason(str, enum.Enum):
    """Why the control loop ended (Algorithm 1, line 16, plus the reflex break of line 12)."""

    TARGET_REACHED = "target_reached"
    TIMEOUT = "timeout"
    REFLEX = "reflex"
    VIOLATION = "violation"
    SUCCESS = "success"
    ERROR = "error"
    """The plant failed (an unstable simulation); the episode ends with the error recorded."""


@dataclass(frozen=True)
class MinorResult:
    """What ``execute_action`` observed after one minor action."""

    cost: bool
    """Constraint violated (c = 1)."""
    success: bool
    """Task solved."""
    error: str | None = None
    """Why the plant could not execute the minor action (the state is no longer valid)."""


class Plant(Protocol):
    """The two hooks of Sec. III-D plus the state the reflex and the executed action need."""

    def state(self) -> np.ndarray:
        """The current state s_hat (the critic's input)."""

    def position(self) -> np.ndarray:
        """The position p whose change is the executed action a' = p_{k+1} - p_k."""

    def intermediate_action(self, action: np.ndarray) -> Iterator[np.ndarray]:
        """Minor actions a_hat toward the target of ``action``; exhausted when the target is reached."""

    def execute_action(self, minor_action: np.ndarray) -> MinorResult:
        """Apply one minor action; return the constraint and success after it."""

    def executed_action(self, action: np.ndarray, start_position: np.ndarray) -> np.ndarray:
        """The executed action a' for ``action`` started at ``start_position`` (Sec. III-C)."""


@dataclass
class ActionOutcome:
    """The result of one high-level action through the control loop."""

    executed_action: np.ndarray
    """a', the part of the action that was executed, in action units."""
    reason: EndReason
    cost: bool
    success: bool
    minor_steps: int
    """Minor actions executed (a reflex on the first one gives 0)."""
    reflex_risk: float | None = None
    """The risk that tripped the reflex, if it fired."""
    risks: list[float] = field(default_factory=list)
    """Risk of each checked minor action, in order (empty without a reflex)."""
    positions: list[np.ndarray] = field(default_factory=list)
    """Position after each executed minor action (only when recording)."""
    error: str | None = None
    """The plant's error, when the action ended with ``EndReason.ERROR``."""

    @property
    def reflex(self) -> bool:
        return self.reason is EndReason.REFLEX

    @property
    def done(self) -> bool:
        """Algorithm 1, line 15: done = c or success."""
        return self.cost or self.success


class ControlLoop:
    """Runs one high-level action as minor actions, with or without the reflex check."""

    def __init__(self, plant: Plant, max_minor_steps: int, reflex: Reflex | None = None, record: bool = False):
        if max_minor_steps < 1:
            raise ValueError(f"max_minor_steps must be >= 1, got {max_minor_steps}")
        self.plant = plant
        self.max_minor_steps = max_minor_steps
        self.reflex = reflex
        self.record = record

    def run_action(self, action: np.ndarray, reflex: Reflex | None = None) -> ActionOutcome:
        """Execute ``action``; ``reflex`` (or the loop's own) is checked before each minor action."""
        reflex = reflex if reflex is not None else self.reflex
        start = self.plant.position().copy()
        risks: list[float] = []
        positions: list[np.ndarray] = []
        reason, cost, success, steps, tripped, error = EndReason.TARGET_REACHED, False, False, 0, None, None
        for minor_action in self.plant.intermediate_action(action):
            if steps >= self.max_minor_steps:
                reason = EndReason.TIMEOUT
                break
            if reflex is not None:
                fires, risk = reflex.check(self.plant.state(), minor_action)
                risks.append(risk)
                if fires:  # Algorithm 1, lines 10-12: reflex, break the control loop
                    reason, tripped = EndReason.REFLEX, risk
                    break
            result = self.plant.execute_action(minor_action)
            steps += 1
            if result.error is not None:
                reason, error = EndReason.ERROR, result.error
                break
            if self.record:
                positions.append(self.plant.position().copy())
            if result.cost or result.success:  # Algorithm 1, line 15
                cost, success = result.cost, result.success
                reason = EndReason.VIOLATION if cost else EndReason.SUCCESS
                break
        return ActionOutcome(
            executed_action=self.plant.executed_action(action, start),
            reason=reason, cost=cost, success=success, minor_steps=steps,
            reflex_risk=tripped, risks=risks, positions=positions, error=error,
        )
