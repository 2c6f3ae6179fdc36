"""Parameters given to a node that it does not declare. rclpy keeps a params file's or ``-p``'s values for
names a node never declares without a word, so a typo (``actoin_time``) on a robot would leave the node
running on the default. ``require_declared`` at the end of a node's constructor makes it an error."""
from __future__ import annotations

from rclpy.node import Node


def undeclared_overrides(node: Node) -> list[str]:
    """The names given to ``node`` (params files, ``-p``) that it has not declared, sorted."""
    overrides = getattr(node, "_parameter_overrides", {})  # rclpy's per-node overrides (no public accessor)
    return sorted(name for name in overrides if not node.has_parameter(name))


def require_declared(node: Node) -> None:
    """ValueError naming the parameters given to ``node`` that it does not declare, and those it does."""
    unknown = undeclared_overrides(node)
    if unknown:
        known = sorted(node.get_parameters_by_prefix(""))
        raise ValueError(f"unknown parameter{'s' if len(unknown) > 1 else ''} of {node.get_name()}: "
                         f"{', '.join(unknown)} (its parameters: {', '.join(known)})")
