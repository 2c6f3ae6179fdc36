"""``bresa``: one command whose subcommands mirror the ``ros2 run`` executables.

``bresa train ...`` is ``ros2 run bresa_agent train ...``; ``bresa sim maze`` is ``ros2 run bresa_sim maze``;
``bresa controller`` is ``ros2 run bresa_controller controller``. The executables are the console
scripts of the bresa_* packages, so the same commands work with and without a ROS 2 CLI.
"""
from __future__ import annotations

import sys
from importlib.metadata import distribution, PackageNotFoundError
from typing import Sequence

PACKAGES = {"agent": "bresa_agent", "sim": "bresa_sim", "controller": "bresa_controller"}
"""Subcommand prefix -> ROS package; a bare executable name is looked up in bresa_agent."""


def strip_ros_args(argv: Sequence[str]) -> list[str]:
    """The command line without its ROS arguments (``--ros-args ... [--]``), which ros2 run / launch append;
    rclpy.init reads those from sys.argv."""
    out, inside = [], False
    for arg in argv:
        if arg == "--ros-args":
            inside = True
        elif inside and arg == "--":
            inside = False
        elif not inside:
            out.append(arg)
    return out


def executables(package: str) -> dict[str, object]:
    """The console scripts a package installs (its ``lib/<package>`` executables)."""
    try:
        eps = distribution(package).entry_points
    except PackageNotFoundError:
        return {}
    return {ep.name: ep for ep in eps if ep.group == "console_scripts" and ep.name != "bresa"}


def _usage() -> str:
    lines = ["usage: bresa <executable> [args...]  (= ros2 run bresa_agent <executable>)",
             "       bresa <sim|controller|agent> <executable> [args...]", "", "executables:"]
    for prefix, package in PACKAGES.items():
        for name in sorted(executables(package)):
            lines.append(f"  {'' if package == 'bresa_agent' else prefix + ' '}{name:<12} ros2 run {package} {name}")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    if not args or args[0] in ("-h", "--help"):
        print(_usage())
        return 0 if args else 2
    package = "bresa_agent"
    if args[0] in PACKAGES:
        package = PACKAGES[args.pop(0)]
        if not args and package.removeprefix("bresa_") not in executables(package):
            print(_usage(), file=sys.stderr)
            return 2
    # `bresa sim maze` -> bresa_sim's `maze`; `bresa controller` -> bresa_controller's `controller`
    table = executables(package)
    name = args[0] if args and args[0] in table else package.removeprefix("bresa_")
    if name not in table:
        print(f"bresa: no executable {args[0]!r} in {package}\n\n{_usage()}", file=sys.stderr)
        return 2
    if args and args[0] == name:
        args.pop(0)
    entry = table[name].load()
    sys.argv = [f"bresa {name}", *args]
    result = entry(args)
    return int(result or 0)


if __name__ == "__main__":
    sys.exit(main())

