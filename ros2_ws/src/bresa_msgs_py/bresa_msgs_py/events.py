"""The events between the agent and the controller: action, reflex, action result and critic update.

Encoding. ActionCommand, ReflexEvent and ActionResult are numeric, so they travel as
std_msgs/Float64MultiArray with a labelled layout: ``layout.dim[i]`` is one field, ``label`` its name,
``size`` (= ``stride``) its number of values, in a fixed order, ``data_offset`` 0, and ``data`` the
fields' values concatenated. ``ros2 topic echo`` then shows every field by name, the message costs no
JSON parsing in the controller's callback, and ``from_msg`` rejects a message whose labels or sizes are
not exactly the expected ones (for example a ReflexEvent published on the action topic).
Integers (seq, counts, the reason's index in REASONS) are exact in float64 up to 2**53, bools are 0/1,
and a stamp is the pair [sec, nanosec] of builtin_interfaces/Time (ns since the epoch exceed 2**53).
ActionResult's error text rides in the label of a last, zero-size dimension: ``"error:" + text``.
CriticUpdate carries a path, not numbers: std_msgs/String with JSON ``{"path": ..., "version": ...}``.

Field orders (label: size):
- ActionCommand: seq:1, dp:2, K1:1, K2:1, recovery:1, segment_every:1
- ReflexEvent: seq:1, risk:1, minor_action:4, executed_action:4, stamp:2
- ActionResult: seq:1, executed_action:4, state:12, cost:1, success:1, reason:1, minor_steps:1,
  segments:35k, then error:0

``segments`` holds k rows of SEGMENT_FIELDS (k may be 0): the action's execution in stretches of
``segment_every`` minor actions, as the control loop records them for Q_risk (``agent.segment_every``).

The contract checks what holds for every task (finite, lengths, seq >= 0, known reason); the task's
limits on an action (step size, stiffness range) are ActionLimits, which the controller applies.
"""

from __future__ import annotations

import enum
import json
from dataclasses import dataclass, field

import numpy as np

from bresa_msgs_py.contract import (
    MAX_STAMP_NS,
    NS_PER_S,
    ContractError,
    Record,
    count,
    flag,
    real,
    require_type,
    text,
    vector,
)

ACTION_DIM = 4
"""a = (dp_x, dp_y, K1, K2): the high-level action, also the shape of a_hat and a'."""
STATE_DIM = 12
"""The state s the safety critic Q_risk reads."""
REASONS: tuple[str, ...] = ("target_reached", "timeout", "reflex", "violation", "success", "error", "rejected")
"""Why an action ended: the control loop's end reasons, then "error" (it failed) and "rejected"
(the controller refused the command, e.g. outside ActionLimits). ActionResult sends the index."""
ERROR_LABEL = "error:"

ACTION_FIELDS = (("seq", 1), ("dp", 2), ("K1", 1), ("K2", 1), ("recovery", 1), ("segment_every", 1))
REFLEX_FIELDS = (("seq", 1), ("risk", 1), ("minor_action", ACTION_DIM), ("executed_action", ACTION_DIM), ("stamp", 2))
RESULT_FIELDS = (
    ("seq", 1),
    ("executed_action", ACTION_DIM),
    ("state", STATE_DIM),
    ("cost", 1),
    ("success", 1),
    ("reason", 1),
    ("minor_steps", 1),
)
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


def _pack(fields: tuple[tuple[str, int], ...], values: list[list[float]], extra_labels: tuple[str, ...] = ()):
    """A Float64MultiArray with one labelled dimension per field, then zero-size ``extra_labels``."""
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension

    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=label, size=size, stride=size) for label, size in fields]
    msg.layout.dim += [MultiArrayDimension(label=label, size=0, stride=0) for label in extra_labels]
    msg.data = [float(v) for field in values for v in field]
    return msg


def _unpack(
    msg, fields: tuple[tuple[str, int], ...], kind: str, n_extra: int = 0, rows: tuple[str, int] | None = None
) -> dict[str, np.ndarray]:
    """The fields of a labelled Float64MultiArray; ContractError unless its layout is exactly ``fields``,
    then (with ``rows`` = (label, width)) one dimension of any multiple of ``width`` values, returned as
    (k, width), then ``n_extra`` labels."""
    from std_msgs.msg import Float64MultiArray

    require_type(msg, Float64MultiArray)
    got = [(d.label, d.size) for d in msg.layout.dim]
    n_fields = len(fields) + (rows is not None)
    expected = list(fields) + ([(rows[0], f"{rows[1]}k")] if rows is not None else [])
    if len(got) != n_fields + n_extra or got[: len(fields)] != list(fields):
        raise ContractError(f"{kind} layout must be {expected} (+{n_extra} labels), got {got}")
    sizes = [size for _, size in fields]
    if rows is not None:
        label, size = got[len(fields)]
        if label != rows[0] or size % rows[1]:
            raise ContractError(f"{kind} layout must be {expected} (+{n_extra} labels), got {got}")
        sizes.append(size)
    if msg.layout.data_offset != 0:
        raise ContractError(f"{kind} layout.data_offset must be 0, got {msg.layout.data_offset}")
    total = sum(sizes)
    if len(msg.data) != total:
        raise ContractError(f"{kind} data must have {total} values, got {len(msg.data)}")
    data = np.asarray(msg.data, dtype=np.float64)
    out, start = {}, 0
    for label, size in fields:
        out[label] = data[start : start + size]
        start += size
    if rows is not None:
        out[rows[0]] = data[start : start + sizes[-1]].reshape(-1, rows[1])
    return out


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
    """One high-level action a, agent -> controller on /bresa/action."""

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

    def __post_init__(self) -> None:
        object.__setattr__(self, "seq", count("seq", self.seq))
        object.__setattr__(self, "dp", vector("dp", self.dp, 2))
        object.__setattr__(self, "K1", real("K1", self.K1))
        object.__setattr__(self, "K2", real("K2", self.K2))
        object.__setattr__(self, "recovery", flag("recovery", self.recovery))
        object.__setattr__(self, "segment_every", count("segment_every", self.segment_every, 1_000_000))

    @property
    def action(self) -> np.ndarray:
        """a = (dp_x, dp_y, K1, K2), (4,)."""
        return np.array([*self.dp, self.K1, self.K2])

    def to_msg(self):
        return _pack(
            ACTION_FIELDS,
            [[self.seq], self.dp.tolist(), [self.K1], [self.K2], [float(self.recovery)], [self.segment_every]],
        )

    @classmethod
    def from_msg(cls, msg) -> "ActionCommand":
        f = _unpack(msg, ACTION_FIELDS, "ActionCommand")
        return cls(
            count("seq", f["seq"][0]),
            f["dp"],
            f["K1"][0],
            f["K2"][0],
            flag("recovery", f["recovery"][0]),
            count("segment_every", f["segment_every"][0], 1_000_000),
        )

    @staticmethod
    def seq_of_rejected(msg) -> int:
        """The seq to answer a message that ``from_msg`` rejected with: its first value if that is a valid
        seq, else 0 (the agent then sees a rejection of no action of its own and times out on its one)."""
        try:
            return count("seq", msg.data[0])
        except (ContractError, IndexError, TypeError, AttributeError):
            return 0


@dataclass(frozen=True, eq=False)
class ReflexEvent(Record):
    """The reflex fired on action ``seq``: controller -> agent on /bresa/reflex (Algorithm 1, line 12)."""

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
        object.__setattr__(self, "seq", count("seq", self.seq))
        object.__setattr__(self, "risk", real("risk", self.risk))
        object.__setattr__(self, "minor_action", vector("minor_action", self.minor_action, ACTION_DIM))
        object.__setattr__(self, "executed_action", vector("executed_action", self.executed_action, ACTION_DIM))
        object.__setattr__(self, "stamp_ns", count("stamp_ns", self.stamp_ns, MAX_STAMP_NS))

    def to_msg(self):
        sec, nanosec = divmod(self.stamp_ns, NS_PER_S)
        return _pack(
            REFLEX_FIELDS,
            [[self.seq], [self.risk], self.minor_action.tolist(), self.executed_action.tolist(), [sec, nanosec]],
        )

    @classmethod
    def from_msg(cls, msg) -> "ReflexEvent":
        f = _unpack(msg, REFLEX_FIELDS, "ReflexEvent")
        sec = count("stamp.sec", f["stamp"][0], MAX_STAMP_NS // NS_PER_S)
        nanosec = count("stamp.nanosec", f["stamp"][1], NS_PER_S - 1)
        return cls(
            count("seq", f["seq"][0]), f["risk"][0], f["minor_action"], f["executed_action"], sec * NS_PER_S + nanosec
        )


@dataclass(frozen=True, eq=False)
class ActionResult(Record):
    """How action ``seq`` ended: controller -> agent on /bresa/action_result (Algorithm 1, lines 13-16)."""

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

    def __post_init__(self) -> None:
        object.__setattr__(self, "seq", count("seq", self.seq))
        object.__setattr__(self, "executed_action", vector("executed_action", self.executed_action, ACTION_DIM))
        object.__setattr__(self, "segments", segment_rows("segments", self.segments))
        object.__setattr__(self, "state", vector("state", self.state, STATE_DIM))
        object.__setattr__(self, "cost", flag("cost", self.cost))
        object.__setattr__(self, "success", flag("success", self.success))
        reason = self.reason.value if isinstance(self.reason, enum.Enum) else self.reason  # e.g. EndReason
        if reason not in REASONS:
            raise ContractError(f"reason must be one of {REASONS}, got {self.reason!r}")
        object.__setattr__(self, "reason", reason)
        object.__setattr__(self, "minor_steps", count("minor_steps", self.minor_steps))
        object.__setattr__(self, "error", text("error", self.error))

    @property
    def done(self) -> bool:
        """Algorithm 1, line 15: done = c or success."""
        return self.cost or self.success

    def to_msg(self):
        values = [
            [self.seq],
            self.executed_action.tolist(),
            self.state.tolist(),
            [float(self.cost)],
            [float(self.success)],
            [REASONS.index(self.reason)],
            [self.minor_steps],
            self.segments.reshape(-1).tolist(),
        ]
        return _pack((*RESULT_FIELDS, ("segments", self.segments.size)), values, (ERROR_LABEL + self.error,))

    @classmethod
    def from_msg(cls, msg) -> "ActionResult":
        f = _unpack(msg, RESULT_FIELDS, "ActionResult", n_extra=1, rows=("segments", SEGMENT_WIDTH))
        error_label = msg.layout.dim[-1].label
        if not error_label.startswith(ERROR_LABEL) or msg.layout.dim[-1].size != 0:
            raise ContractError(
                f"ActionResult's last dim must be a zero-size {ERROR_LABEL!r} label, "
                f"got {error_label!r} of size {msg.layout.dim[-1].size}"
            )
        reason = count("reason", f["reason"][0], len(REASONS) - 1)
        return cls(
            count("seq", f["seq"][0]),
            f["executed_action"],
            f["state"],
            flag("cost", f["cost"][0]),
            flag("success", f["success"][0]),
            REASONS[reason],
            count("minor_steps", f["minor_steps"][0]),
            error_label[len(ERROR_LABEL) :],
            f["segments"],
        )


@dataclass(frozen=True, eq=False)
class CriticUpdate(Record):
    """A new Q_risk checkpoint, agent -> controller on /bresa/critic <-> std_msgs/String JSON."""

    path: str
    """The checkpoint file, readable by the controller."""
    version: int
    """Increases with each update; the controller ignores one not newer than what it runs."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "path", text("path", self.path, allow_empty=False))
        object.__setattr__(self, "version", count("version", self.version, 2**63 - 1))

    def to_msg(self):
        from std_msgs.msg import String

        return String(data=json.dumps({"path": self.path, "version": self.version}))

    @classmethod
    def from_msg(cls, msg) -> "CriticUpdate":
        from std_msgs.msg import String

        require_type(msg, String)
        try:
            payload = json.loads(msg.data)
        except (ValueError, RecursionError) as exc:  # (JSONDecodeError is a ValueError; RecursionError: nesting)
            raise ContractError(f"CriticUpdate data must be JSON, got {msg.data[:200]!r}") from exc
        if not isinstance(payload, dict) or set(payload) != {"path", "version"}:
            raise ContractError(f"CriticUpdate data must be an object with keys path and version, got {msg.data!r}")
        if isinstance(payload["version"], float):
            raise ContractError(f"version must be an integer, got {payload['version']!r}")
        return cls(payload["path"], payload["version"])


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
