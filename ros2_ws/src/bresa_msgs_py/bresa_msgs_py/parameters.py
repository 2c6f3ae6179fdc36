"""A node's parameters as given, checked once at start-up and fixed after it.

rclpy keeps a params file's or ``-p``'s values for names a node never declares without a word, and
a params file's section for a misspelt node name (``/bresa_controler``) without a word either, so a
typo on a robot would leave the node running on the defaults. ``require_declared`` at the end of a
node's constructor makes both an error. The nodes read their parameters once, at start-up; ``ros2 param
set`` on a running node would report success and change nothing, so ``require_declared`` also refuses
every later change, saying why.

``declare`` declares one row of a node's parameter table (``bresa_msgs_py.parameter_table``) with its
ParameterDescriptor: the description, the range (``FloatingPointRange`` / ``IntegerRange``), what a range cannot
say (``additional_constraints``) and ``read_only``, so that ``ros2 param describe`` shows them and rclpy refuses a
later set of a read-only one itself; the value given is then checked against the same row.
"""

from __future__ import annotations

import math
import sys
from typing import Any, Mapping, Sequence

import yaml
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.exceptions import InvalidParameterValueException
from rclpy.node import Node

from bresa_msgs_py.parameter_table import ParameterSpec

INT64_MAX = 2**63 - 1
"""The ends of an IntegerRange without a bound there (its fields are int64)."""
_UNSET = object()
USE_SIM_TIME = "use_sim_time"


def descriptor(spec: ParameterSpec) -> ParameterDescriptor:
    """The ParameterDescriptor of a table's row: its description, its range where a ROS range can hold it (a
    bound left open on one side is the type's end there), the rest in ``additional_constraints``, read-only."""
    d = ParameterDescriptor(
        description=spec.description, additional_constraints=spec.additional_constraints(), read_only=spec.read_only
    )
    if spec.low is None or (spec.low_open and spec.high is None):
        return d  # (no lower bound, or only an open one: in additional_constraints)
    if spec.is_float:
        high = math.inf if spec.high is None else float(spec.high)
        d.floating_point_range = [FloatingPointRange(from_value=float(spec.low), to_value=high, step=0.0)]
    elif spec.is_int:
        high = INT64_MAX if spec.high is None else int(spec.high)
        d.integer_range = [IntegerRange(from_value=int(spec.low), to_value=high, step=0)]
    return d


def declare(node: Node, spec: ParameterSpec, default: Any = _UNSET) -> Any:
    """Declare ``spec`` on ``node`` with its descriptor (``default``: another default than the row's, where it
    follows another parameter) and return the value given, checked against the row (ValueError naming it)."""
    value = spec.default if default is _UNSET else default
    try:
        given = node.declare_parameter(spec.name, value, descriptor(spec)).value
    except InvalidParameterValueException:
        # rclpy refused it for the range: declare it without one to say, in the table's words, why
        given = node.declare_parameter(spec.name, value, ParameterDescriptor(description=spec.description)).value
        spec.check(given)
        raise
    return spec.check(given)


def declare_table(node: Node, table: Mapping[str, ParameterSpec]) -> dict[str, Any]:
    """``declare`` each row of ``table`` in order: ``{name: value}``."""
    return {name: declare(node, spec) for name, spec in table.items()}


def undeclared_overrides(node: Node) -> list[str]:
    """The names given to ``node`` (params files, ``-p``) that it has not declared, sorted."""
    overrides = getattr(node, "_parameter_overrides", {})  # rclpy's per-node overrides (no public accessor)
    return sorted(name for name in overrides if not node.has_parameter(name))


def params_files(argv: Sequence[str]) -> list[str]:
    """The ``--params-file`` paths among the ROS arguments of ``argv`` (``--ros-args ... [--]``)."""
    files, inside = [], False
    for i, arg in enumerate(argv):
        if arg == "--ros-args":
            inside = True
        elif arg == "--":
            inside = False
        elif inside and arg == "--params-file" and i + 1 < len(argv):
            files.append(argv[i + 1])
    return files


def _edits(a: str, b: str) -> int:
    """Levenshtein distance: the single-character insertions, deletions and substitutions from a to b."""
    row = list(range(len(b) + 1))
    for i, ca in enumerate(a, 1):
        prev, row[0] = row[0], i
        for j, cb in enumerate(b, 1):
            prev, row[j] = row[j], min(row[j] + 1, row[j - 1] + 1, prev + (ca != cb))
    return row[-1]


def misspelt_sections(node: Node, argv: Sequence[str]) -> list[str]:
    """``file: section`` for each params-file section of ``node``'s namespace whose node name is one or two
    typing slips from ``node``'s (``bresa_controler``); another node's section (the graph's, the driver's, a
    sibling such as ``bresa_controller_dry``) and other namespaces' are left alone. ``argv``: the command
    line that rclpy was started with (the node executables give it ``sys.argv``)."""
    namespace, _, name = node.get_fully_qualified_name().lstrip("/").rpartition("/")
    found = []
    for path in params_files(argv):
        try:
            with open(path) as f:
                sections = yaml.safe_load(f) or {}
        except (OSError, yaml.YAMLError):
            continue  # (rcl has read it already, or failed on it)
        for key in sections if isinstance(sections, dict) else ():
            their_namespace, _, theirs = str(key).strip("/").rpartition("/")
            if their_namespace == namespace and theirs != name and "*" not in theirs and _edits(theirs, name) <= 2:
                found.append(f"{path}: {key}")
    return found


def refuse_changes(node: Node) -> None:
    """Every later ``set_parameters`` on ``node`` fails, saying why (its values are read at start-up)."""

    def refuse(params) -> SetParametersResult:
        changed = [p.name for p in params if node.has_parameter(p.name)]  # (a declaration runs this too)
        if not changed:
            return SetParametersResult(successful=True)
        return SetParametersResult(
            successful=False,
            reason=f"{node.get_name()} reads its parameters at start-up "
            f"({', '.join(changed)}): restart it with the new values",
        )

    node.add_on_set_parameters_callback(refuse)


def describe_use_sim_time(node: Node) -> None:
    """rclpy declares ``use_sim_time`` on every node without a description: give it one, read-only as the rest
    (the clock is chosen at start-up: a launch file or params file sets it)."""
    if node.has_parameter(USE_SIM_TIME) and not node.describe_parameter(USE_SIM_TIME).read_only:
        node.set_descriptor(
            USE_SIM_TIME,
            ParameterDescriptor(
                type=ParameterType.PARAMETER_BOOL,
                description="Take the node's time from /clock (the lockstep sim's) instead of the wall clock "
                "(rclpy's own parameter).",
                read_only=True,
            ),
        )


def require_declared(node: Node, argv: Sequence[str] | None = None) -> None:
    """ValueError naming the parameters given to ``node`` that it does not declare (and those it does), or
    a params-file section whose node name is a misspelling of its own; then fixes its parameters."""
    unknown = undeclared_overrides(node)
    if unknown:
        known = sorted(node.get_parameters_by_prefix(""))
        raise ValueError(
            f"unknown parameter{'s' if len(unknown) > 1 else ''} of {node.get_name()}: "
            f"{', '.join(unknown)} (its parameters: {', '.join(known)})"
        )
    misspelt = misspelt_sections(node, sys.argv if argv is None else argv)
    if misspelt:
        raise ValueError(
            f"params file section {misspelt[0]} is not {node.get_fully_qualified_name()}, whose "
            "parameters it seems meant for: misspelt?"
        )
    describe_use_sim_time(node)
    refuse_changes(node)
