"""A node's parameters as given, checked once at start-up and fixed after it.

rclpy keeps a params file's or ``-p``'s values for names a node never declares without a word, and
a params file's section for a misspelt node name (``/bresa_controler``) without a word either, so a
typo on a robot would leave the node running on the defaults. ``require_declared`` at the end of a
node's constructor makes both an error. The nodes read their parameters once, at start-up; ``ros2 param
set`` on a running node would report success and change nothing, so ``require_declared`` also refuses
every later change, saying why.
"""

from __future__ import annotations

import sys
from typing import Sequence

import yaml
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node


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
    refuse_changes(node)
