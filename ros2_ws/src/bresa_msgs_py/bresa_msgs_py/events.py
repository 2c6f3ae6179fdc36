"""The events between the agent and the controller: action, reflex, action result and critic update.

Encoding. Each travels as its typed message of ``bresa_interfaces`` (ros2_ws/src/bresa_interfaces/msg:
ActionCommand, ReflexEvent, ActionResult, CriticUpdate), so ``ros2 topic echo`` and ``ros2 interface
show`` show every field by name and a C++ node or any typed subscriber can use them. The dataclasses
here are the one place that converts: ``to_msg()`` builds the message (with copies of the arrays, which
are read-only here), ``from_msg()`` reads one back and checks it as the constructor does, raising
ContractError naming the field (a message of another type, a non-finite value, a count out of range, a
stamp that is not a time, a segment list that is not whole rows). Each message's ``header.stamp`` is the dataclass's ``stamp_ns`` (0: not stamped; ReflexEvent
always is: the agent measures the reflex latency from it).

ActionResult's ``reason`` travels as its index in REASONS, the message's constants (TARGET_REACHED=0 ...
REJECTED=6); its ``segments`` are k rows of SEGMENT_FIELDS, flattened (k may be 0): the action's
execution in stretches of ``segment_every`` minor actions, as the control loop records them for Q_risk
(``agent.segment_every``).

The contract checks what holds for every task (finite, lengths, counts, known reason); the task's
limits on an action (step size, stiffness range) are ActionLimits, which the controller applies.
The message classes are imported when a message is built or read, so the dataclasses work without
ROS (bresa_interfaces is built by ``make build``; docs/interfaces.md).
"""

from __future__ import annotations

import array
import enum
from dataclasses import dataclass, field

import numpy as np

from bresa_msgs_py.contract import (
    MAX_STAMP_NS,
    ContractError,
    Record,
    count,
    flag,
    from_stamp,
    real,
    require_type,
    text,
    to_stamp,
    vector,
)

ACTION_DIM = 4
"""a = (dp_x, dp_y, K1, K2): the high-level action, also the shape of a_hat and a'."""
STATE_DIM = 12
"""The state s the safety critic Q_risk reads."""
REASONS: tuple[str, ...] = ("target_reached", "timeout", "reflex", "violation", "success", "error", "rejected")
"""Why an action ended: the control loop's end reasons, then "error" (it failed) and "rejected"
(the controller refused the command, e.g. outside ActionLimits). ActionResult sends the index, which is
the message's constant of the same name in capitals."""
UINT32_MAX = 2**32 - 1
UINT64_MAX = 2**64 - 1
PATH_MAX = 4096
"""Bytes of a file path, its NUL included, on Linux: a CriticUpdate's path must be shorter."""

SEGMENT_FIELDS = (
    ("state", STATE_DIM),
    ("minor_action", ACTION_DIM),
    ("next_state", STATE_DIM),
    ("cost", 1),
    ("success", 1),
    ("continued", 1),
    ("next_minor_action", ACTION_DIM),
)
"""One row of ActionResult.segments: (s_hat, a_hat, s_hat', c, success) of a segment, and whether the action
went on after it (``continued``) with ``next_minor_action`` (zeros when it did not)."""
SEGMENT_WIDTH = sum(size for _, size in SEGMENT_FIELDS)
_SEGMENT_FLAGS = (28, 29, 30)
"""Columns of cost, success and continued in a segment row."""


def _stamped(msg, stamp_ns: int):
    """``msg`` with ``header.stamp`` set to ``stamp_ns``."""
    msg.header.stamp = to_stamp(stamp_ns)
    return msg


def segment_rows(name: str, value) -> np.ndarray:
    """``value`` as read-only (k, SEGMENT_WIDTH) float64 rows: finite, with 0/1 cost, success and continued."""
    try:
        array = np.array(value, dtype=np.float64).reshape(-1, SEGMENT_WIDTH)
    except (TypeError, ValueError) as exc:
        raise ContractError(f"{name} must be rows of {SEGMENT_WIDTH} numbers, got shape {np.shape(value)}") from exc
    if not np.all(np.isfinite(array)):
        raise ContractError(f"{name} must be finite")
    flags = array[:, _SEGMENT_FLAGS]
    if not np.all((flags == 0.0) | (flags == 1.0)):
        raise ContractError(f"{name}: cost, success and continued must be 0 or 1, got {flags.tolist()}")
    array.setflags(write=False)
    return array


def segment_fields(row: np.ndarray) -> dict[str, np.ndarray]:
    """One segment row split into SEGMENT_FIELDS (views)."""
    out, start = {}, 0
    for label, size in SEGMENT_FIELDS:
        out[label] = row[start : start + size]
        start += size
    return out


def segment_row(state, minor_action, next_state, cost: bool, success: bool, next_minor_action=None) -> np.ndarray:
    """One segment as a row of SEGMENT_FIELDS (``segment_fields`` reads it back); ``next_minor_action``
    None: the action ended with the segment (continued 0)."""
    continued = next_minor_action is not None
    return np.concatenate(
        [
            state,
            minor_action,
            next_state,
            [float(cost), float(success), float(continued)],
            next_minor_action if continued else np.zeros(ACTION_DIM),
        ]
    )


@dataclass(frozen=True, eq=False)
class ActionCommand(Record):
    """One high-level action a, agent -> controller on /bresa/action (bresa_interfaces/ActionCommand)."""

    seq: int
    """The action's number; the controller echoes it in ReflexEvent and ActionResult."""
    dp: np.ndarray
    """(2,) m, the end effector's displacement in the task plane."""
    K1: float
    """Stiffness along the first task axis, N/m."""
    K2: float
    """Stiffness along the second task axis, N/m."""
    recovery: bool
    """True when a comes from the recovery policy pi_rec rather than the task policy."""
    segment_every: int = 0
    """Report the execution in segments of this many minor actions in the ActionResult (0: none)."""
    stamp_ns: int = 0
    """When the agent decided, ns since the clock's epoch (0: not stamped)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "seq", count("seq", self.seq, UINT64_MAX))
        object.__setattr__(self, "dp", vector("dp", self.dp, 2))
        object.__setattr__(self, "K1", real("K1", self.K1))
        object.__setattr__(self, "K2", real("K2", self.K2))
        object.__setattr__(self, "recovery", flag("recovery", self.recovery))
        object.__setattr__(self, "segment_every", count("segment_every", self.segment_every, 1_000_000))
        object.__setattr__(self, "stamp_ns", count("stamp_ns", self.stamp_ns, MAX_STAMP_NS))

    @property
    def action(self) -> np.ndarray:
        """a = (dp_x, dp_y, K1, K2), (4,)."""
        return np.array([*self.dp, self.K1, self.K2])

    def to_msg(self):
        from bresa_interfaces.msg import ActionCommand as Msg

        msg = Msg(
            seq=self.seq,
            dp=self.dp.copy(),
            k1=self.K1,
            k2=self.K2,
            recovery=self.recovery,
            segment_every=self.segment_every,
        )
        return _stamped(msg, self.stamp_ns)

    @classmethod
    def from_msg(cls, msg) -> "ActionCommand":
        from bresa_interfaces.msg import ActionCommand as Msg

        require_type(msg, Msg)
        return cls(msg.seq, msg.dp, msg.k1, msg.k2, msg.recovery, msg.segment_every, from_stamp(msg.header.stamp))

    @staticmethod
    def seq_of_rejected(msg) -> int:
        """The seq to answer a message that ``from_msg`` rejected with: its ``seq`` if that is a valid one,
        else 0 (the agent then sees a rejection of no action of its own and times out on its one)."""
        try:
            return count("seq", msg.seq, UINT64_MAX)
        except (ContractError, AttributeError):
            return 0


@dataclass(frozen=True, eq=False)
class ReflexEvent(Record):
    """The reflex fired on action ``seq``: controller -> agent on /bresa/reflex (Algorithm 1, line 12;
    bresa_interfaces/ReflexEvent)."""

    seq: int
    """The ActionCommand whose minor action tripped the reflex."""
    risk: float
    """eps_risk = Q_risk(s, a_hat), above eps_safe."""
    minor_action: np.ndarray
    """a_hat, (4,): the minor action that was not executed."""
    executed_action: np.ndarray
    """a', (4,): the part of the action executed before the reflex."""
    stamp_ns: int
    """When the reflex fired, ns since the clock's epoch."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "seq", count("seq", self.seq, UINT64_MAX))
        object.__setattr__(self, "risk", real("risk", self.risk))
        object.__setattr__(self, "minor_action", vector("minor_action", self.minor_action, ACTION_DIM))
        object.__setattr__(self, "executed_action", vector("executed_action", self.executed_action, ACTION_DIM))
        object.__setattr__(self, "stamp_ns", count("stamp_ns", self.stamp_ns, MAX_STAMP_NS))

    def to_msg(self):
        from bresa_interfaces.msg import ReflexEvent as Msg

        msg = Msg(
            seq=self.seq,
            risk=self.risk,
            minor_action=self.minor_action.copy(),
            executed_action=self.executed_action.copy(),
        )
        return _stamped(msg, self.stamp_ns)

    @classmethod
    def from_msg(cls, msg) -> "ReflexEvent":
        from bresa_interfaces.msg import ReflexEvent as Msg

        require_type(msg, Msg)
        return cls(msg.seq, msg.risk, msg.minor_action, msg.executed_action, from_stamp(msg.header.stamp))


@dataclass(frozen=True, eq=False)
class ActionResult(Record):
    """How action ``seq`` ended: controller -> agent on /bresa/action_result (Algorithm 1, lines 13-16;
    bresa_interfaces/ActionResult)."""

    seq: int
    """The ActionCommand this answers."""
    executed_action: np.ndarray
    """a', (4,): what was executed (Sec. III-C), the action the agent stores."""
    state: np.ndarray
    """s', (12,): the state after the action."""
    cost: bool
    """c: the constraint was violated."""
    success: bool
    """The task was solved."""
    reason: str
    """One of REASONS (a str enum such as the control loop's EndReason is stored as its value)."""
    minor_steps: int
    """Minor actions executed (0 when the reflex fires on the first one)."""
    error: str = ""
    """What went wrong, for reason "error" or "rejected"; free text."""
    segments: np.ndarray = field(default_factory=lambda: np.zeros((0, SEGMENT_WIDTH)))
    """(k, SEGMENT_WIDTH) rows of SEGMENT_FIELDS, when the command asked for ``segment_every`` > 0."""
    stamp_ns: int = 0
    """When the action ended, ns since the clock's epoch (0: not stamped)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "seq", count("seq", self.seq, UINT64_MAX))
        object.__setattr__(self, "executed_action", vector("executed_action", self.executed_action, ACTION_DIM))
        object.__setattr__(self, "segments", segment_rows("segments", self.segments))
        object.__setattr__(self, "state", vector("state", self.state, STATE_DIM))
        object.__setattr__(self, "cost", flag("cost", self.cost))
        object.__setattr__(self, "success", flag("success", self.success))
        reason = self.reason.value if isinstance(self.reason, enum.Enum) else self.reason  # e.g. EndReason
        if reason not in REASONS:
            raise ContractError(f"reason must be one of {REASONS}, got {self.reason!r}")
        object.__setattr__(self, "reason", reason)
        object.__setattr__(self, "minor_steps", count("minor_steps", self.minor_steps, UINT32_MAX))
        object.__setattr__(self, "error", text("error", self.error))
        object.__setattr__(self, "stamp_ns", count("stamp_ns", self.stamp_ns, MAX_STAMP_NS))

    @property
    def done(self) -> bool:
        """Algorithm 1, line 15: done = c or success."""
        return self.cost or self.success

    def to_msg(self):
        from bresa_interfaces.msg import ActionResult as Msg

        msg = Msg(seq=self.seq, executed_action=self.executed_action.copy(), state=self.state.copy(), cost=self.cost)
        msg.success, msg.reason, msg.minor_steps = self.success, REASONS.index(self.reason), self.minor_steps
        msg.error = self.error
        msg.segments = array.array("d", self.segments.tobytes())
        return _stamped(msg, self.stamp_ns)

    @classmethod
    def from_msg(cls, msg) -> "ActionResult":
        from bresa_interfaces.msg import ActionResult as Msg

        require_type(msg, Msg)
        reason = count("reason", msg.reason, len(REASONS) - 1)
        segments = np.frombuffer(msg.segments, dtype=np.float64)
        if segments.size % SEGMENT_WIDTH:
            raise ContractError(f"segments must be rows of {SEGMENT_WIDTH} numbers, got {segments.size} numbers")
        return cls(
            msg.seq,
            msg.executed_action,
            msg.state,
            msg.cost,
            msg.success,
            REASONS[reason],
            msg.minor_steps,
            msg.error,
            segments,
            from_stamp(msg.header.stamp),
        )


@dataclass(frozen=True, eq=False)
class CriticUpdate(Record):
    """A new Q_risk checkpoint, agent -> controller on /bresa/critic (bresa_interfaces/CriticUpdate)."""

    path: str
    """The checkpoint file, readable by the controller (shorter than PATH_MAX bytes)."""
    version: int
    """Increases with each update; the controller ignores one not newer than what it runs."""
    stamp_ns: int = 0
    """When the critic was exported, ns since the clock's epoch (0: not stamped)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "path", text("path", self.path, allow_empty=False))
        if len(self.path.encode(errors="surrogatepass")) >= PATH_MAX:
            raise ContractError(f"path must be shorter than {PATH_MAX} bytes, got {self.path!r}")
        object.__setattr__(self, "version", count("version", self.version, 2**63 - 1))
        object.__setattr__(self, "stamp_ns", count("stamp_ns", self.stamp_ns, MAX_STAMP_NS))

    def to_msg(self):
        from bresa_interfaces.msg import CriticUpdate as Msg

        return _stamped(Msg(path=self.path, version=self.version), self.stamp_ns)

    @classmethod
    def from_msg(cls, msg) -> "CriticUpdate":
        from bresa_interfaces.msg import CriticUpdate as Msg

        require_type(msg, Msg)
        return cls(msg.path, msg.version, from_stamp(msg.header.stamp))


@dataclass(frozen=True)
class ActionLimits:
    """The task's bounds on an ActionCommand (the maze task's action box), applied by the controller."""

    dp_max: float = 0.03
    """|dp_x|, |dp_y| <= dp_max, m."""
    stiffness_min: float = 300.0
    """K1, K2 >= stiffness_min, N/m."""
    stiffness_max: float = 1000.0
    """K1, K2 <= stiffness_max, N/m."""

    def __post_init__(self) -> None:
        for name in ("dp_max", "stiffness_min", "stiffness_max"):
            if real(name, getattr(self, name)) <= 0:
                raise ContractError(f"{name} must be > 0, got {getattr(self, name)}")
        if self.stiffness_min > self.stiffness_max:
            raise ContractError(f"stiffness_min {self.stiffness_min} exceeds stiffness_max {self.stiffness_max}")

    def check(self, cmd: ActionCommand) -> ActionCommand:
        """``cmd`` if it lies within the limits; otherwise ContractError naming the field and value."""
        for axis, d in zip("xy", cmd.dp):
            if abs(d) > self.dp_max:
                raise ContractError(f"dp_{axis} = {d} m is outside [-{self.dp_max}, {self.dp_max}]")
        for name in ("K1", "K2"):
            k = getattr(cmd, name)
            if not self.stiffness_min <= k <= self.stiffness_max:
                raise ContractError(f"{name} = {k} N/m is outside [{self.stiffness_min}, {self.stiffness_max}]")
        return cmd
