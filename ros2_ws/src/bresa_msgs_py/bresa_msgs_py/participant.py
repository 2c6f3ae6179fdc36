"""A node on a DDS participant of its own, beside a process's main one.

Between processes on one host, Fast DDS sends through shared memory, and a send locks a mutex inside the
receiver's port. A process stopped or killed while it holds one makes every send into that port wait out Fast
DDS's interprocess lock timeout, with the sending participant's other sends queued behind it. A process that
hears one side and talks to another (the torque guard, the rigs' relay) keeps the two on separate participants,
so that a peer stopped in mid-send into one port cannot stall what goes through the other (docs/robot.md).
One rclpy context is one participant.
"""

from __future__ import annotations

from typing import Sequence

import rclpy
from rclpy.context import Context
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions


def own_participant(name: str, args: Sequence[str] | None = None) -> Node:
    """A node ``name`` on a participant (context) of its own, with the process's ``args`` (its remaps apply;
    its ``__node:=`` one would rename this node too, so a node-local rename keeps ``name``). It serves no
    parameters and logs nothing to /rosout; it installs no signal handler (the process's own stay)."""
    context = Context()
    rclpy.init(args=args, context=context, signal_handler_options=SignalHandlerOptions.NO)
    return Node(
        name,
        context=context,
        start_parameter_services=False,
        enable_rosout=False,
        cli_args=["--ros-args", "-r", f"__node:={name}"],
    )


def close_participant(node: Node) -> None:
    """The node of ``own_participant`` destroyed and its participant shut down (if not already)."""
    context = node.context
    node.destroy_node()
    rclpy.try_shutdown(context=context)
