"""The control loop of Algorithm 1 (lines 7-16), written once for every task and host.

A plant offers the paper's two hooks: ``intermediate_action(a)`` yields the minor actions of a
high-level action (it keeps the trajectory memory and iteration index as a generator), and
``execute_action(a_hat)`` applies one, advancing the state and reporting the constraint and success.
The loop asks the reflex (when given) about each minor action *before* it runs and breaks on a risk
above eps_safe. The baseline (Eq. 1) runs the same loop without a reflex.
"""

from __future__ import annotations

import dataclasses
import enum
import math
from dataclasses import dataclass, field
from typing import Callable, Iterator, Protocol

import numpy as np

from bresa_core.reflex import Reflex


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

    @staticmethod
    def of(cost: bool, success: bool) -> "MinorResult":
        """The result without an error, one shared (immutable) instance per (cost, success): a plant
        returns one at every 1 kHz tick, and a new frozen dataclass costs about a microsecond."""
        return _RESULTS[2 * bool(cost) + bool(success)]


_RESULTS = tuple(MinorResult(cost, success) for cost in (False, True) for success in (False, True))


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


@dataclass(frozen=True)
class Segment:
    """A stretch of an action's execution as a Q_risk tuple (s_hat, a_hat, s_hat', c): the state and the
    minor action at its first tick (what the reflex asks the critic about), the state after its last
    executed minor action and the constraint there. Recorded when ``ControlLoop.segment_every`` > 0."""

    state: np.ndarray
    minor_action: np.ndarray
    next_state: np.ndarray
    cost: bool
    success: bool
    next_minor_action: np.ndarray | None = None
    """The minor action that came next in the same action, executed or stopped by the reflex (the
    continuation of the trajectory at ``next_state``); None when the action ended with the segment."""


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
    states: list[np.ndarray] = field(default_factory=list)
    """State s_hat after each executed minor action (only when recording): what a recorded episode shows
    besides the position (the maze's measured contact force)."""
    error: str | None = None
    """The plant's error, when the action ended with ``EndReason.ERROR``."""
    segments: list[Segment] = field(default_factory=list)
    """The executed minor actions in stretches of ``ControlLoop.segment_every`` (empty when 0)."""

    @property
    def reflex(self) -> bool:
        return self.reason is EndReason.REFLEX

    @property
    def done(self) -> bool:
        """Algorithm 1, line 15: done = c or success."""
        return self.cost or self.success


class ActionRun:
    """One high-level action through the control loop, one minor action per ``step()``.

    ``ControlLoop.run_action`` steps it to the end in one call (training, in one process); the
    controller node steps it once per joint-state message (the graph), so both hosts run this code."""

    def __init__(self, loop: "ControlLoop", action: np.ndarray, reflex: Reflex | None):
        self.loop, self.plant, self.action, self.reflex = loop, loop.plant, action, reflex
        self.start = self.plant.position().copy()
        self._minor_actions = iter(self.plant.intermediate_action(action))
        self.steps = 0
        self.risks: list[float] = []
        self.positions: list[np.ndarray] = []
        self.states: list[np.ndarray] = []
        self.tripped_minor_action: np.ndarray | None = None
        """The minor action a_hat whose risk fired the reflex."""
        self.outcome: ActionOutcome | None = None
        self.segments: list[Segment] = []
        self._segment: tuple[np.ndarray, np.ndarray, int] | None = None
        """(s_hat, a_hat, steps) at the first minor action of the open segment."""
        self._awaiting_next = False
        """The last closed segment ended inside the action: the next minor action is its continuation."""

    def _close_segment(self, cost: bool = False, success: bool = False) -> None:
        state, minor_action, _ = self._segment
        self.segments.append(Segment(state, minor_action, self.plant.state().copy(), cost, success))
        self._segment = None

    def _end(
        self,
        reason: EndReason,
        cost: bool = False,
        success: bool = False,
        risk: float | None = None,
        error: str | None = None,
    ) -> ActionOutcome:
        if self._segment is not None and error is None:
            self._close_segment(cost, success)
        self.outcome = ActionOutcome(
            executed_action=self.plant.executed_action(self.action, self.start),
            reason=reason,
            cost=cost,
            success=success,
            minor_steps=self.steps,
            reflex_risk=risk,
            risks=self.risks,
            positions=self.positions,
            states=self.states,
            error=error,
            segments=self.segments,
        )
        return self.outcome

    def step(self) -> ActionOutcome | None:
        """The next minor action: reflex check (Algorithm 1, lines 9-13), then execution and the constraint
        (line 15). Returns the outcome once the action has ended, else None."""
        if self.outcome is not None:
            return self.outcome
        minor_action = next(self._minor_actions, None)
        if minor_action is None:
            return self._end(EndReason.TARGET_REACHED)
        loop, plant, reflex = self.loop, self.plant, self.reflex
        if self.steps >= loop.max_minor_steps:
            return self._end(EndReason.TIMEOUT)
        if self._awaiting_next:
            self.segments[-1] = dataclasses.replace(
                self.segments[-1], next_minor_action=np.array(minor_action, dtype=np.float64)
            )
            self._awaiting_next = False
        risk = math.nan
        if reflex is not None:
            fires, risk = reflex.check(plant.state(), minor_action)
            self.risks.append(risk)
            if fires:  # Algorithm 1, lines 10-12: reflex, break the control loop
                self.tripped_minor_action = minor_action
                return self._end(EndReason.REFLEX, risk=risk)
        segment_every = loop.segment_every
        if segment_every > 0 and self._segment is None:
            self._segment = (plant.state().copy(), np.array(minor_action, dtype=np.float64), self.steps)
        result = plant.execute_action(minor_action)
        self.steps += 1
        if result.error is not None:
            return self._end(EndReason.ERROR, error=result.error)
        if loop.record:
            self.positions.append(plant.position().copy())
            self.states.append(plant.state().copy())
        if loop.observer is not None:
            loop.observer(plant.state(), minor_action, risk)
        if result.cost or result.success:  # Algorithm 1, line 15
            return self._end(EndReason.VIOLATION if result.cost else EndReason.SUCCESS, result.cost, result.success)
        if self._segment is not None and self.steps - self._segment[2] >= segment_every:
            self._close_segment()
            self._awaiting_next = True
        return None


class ControlLoop:
    """Runs one high-level action as minor actions, with or without the reflex check."""

    def __init__(
        self,
        plant: Plant,
        max_minor_steps: int,
        reflex: Reflex | None = None,
        record: bool = False,
        segment_every: int = 0,
    ):
        if max_minor_steps < 1:
            raise ValueError(f"max_minor_steps must be >= 1, got {max_minor_steps}")
        if segment_every < 0:
            raise ValueError(f"segment_every must be >= 0, got {segment_every}")
        self.plant = plant
        self.max_minor_steps = max_minor_steps
        self.reflex = reflex
        self.record = record
        self.segment_every = segment_every
        """Record the execution in segments of this many minor actions (0: none), as Q_risk tuples."""
        self.observer: Callable[[np.ndarray, np.ndarray, float], None] | None = None
        """Called after each executed minor action with (the state after it, the minor action, the risk the
        reflex read for it, NaN without a reflex); the arrays are live: copy what is kept."""

    def begin(self, action: np.ndarray, reflex: Reflex | None = None) -> ActionRun:
        """Start ``action``; ``reflex`` (or the loop's own) is checked before each minor action."""
        return ActionRun(self, action, reflex if reflex is not None else self.reflex)

    def run_action(self, action: np.ndarray, reflex: Reflex | None = None) -> ActionOutcome:
        """Execute ``action`` to its end (Algorithm 1, lines 7-16)."""
        run = self.begin(action, reflex)
        while (outcome := run.step()) is None:
            pass
        return outcome
