# PYTHON_ARGCOMPLETE_OK
"""``bresa``: one command whose subcommands mirror the ``ros2 run`` executables.

``bresa train ...`` is ``ros2 run bresa_agent train ...``; ``bresa sim maze`` is ``ros2 run bresa_sim maze``;
``bresa controller`` is ``ros2 run bresa_controller controller``. The executables are the console
scripts of the bresa_* packages, so the same commands work with and without a ROS 2 CLI.

``bresa --help`` lists them with one line each (``SUMMARIES``), ``bresa --version`` gives the package
version. Shell completion, with argcomplete installed: ``eval "$(register-python-argcomplete bresa)"``;
it completes the commands, and then the options of the one being typed from its own parser.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import os
import shlex
import signal
import sys
import threading
from importlib.metadata import PackageNotFoundError, distribution, version
from typing import Sequence

PACKAGES = {"agent": "bresa_agent", "sim": "bresa_sim", "controller": "bresa_controller"}
"""Subcommand prefix -> ROS package; a bare executable name is looked up in bresa_agent."""
SHORTCUTS = {"preflight": "bresa_controller"}
"""Executables of other packages that ``bresa NAME`` reaches without the prefix (``bresa preflight``)."""

SUMMARIES = {
    ("bresa_agent", "train"): "train Bresa or the baseline on a task, over several seeds",
    ("bresa_agent", "evaluate"): "the model test of a trained run (Table I)",
    ("bresa_agent", "compare"): "a table and a bar chart of runs' successes and violations",
    ("bresa_agent", "study"): "one experiment of the paper's evaluation, every job of it, resumable",
    ("bresa_agent", "report"): "a study's report.md and figures",
    ("bresa_agent", "results"): "export a study's results as the repository keeps them",
    ("bresa_agent", "tune"): "Optuna over gamma_safe, gamma_task, eps_safe and a_max",
    ("bresa_agent", "bench"): "benchmarks that print figures: training, the control loop, the graph",
    ("bresa_agent", "launch"): "the node graph (sim, controller, agent) without ros2 launch",
    ("bresa_agent", "faults"): "the fault catalogue against the real components: a row per fault, pass or fail",
    ("bresa_agent", "record"): "every topic of the graph into an MCAP file",
    ("bresa_agent", "offline"): "what a maze offline dataset holds: its violations by stiffness, size and area",
    ("bresa_agent", "trigger"): "call a std_srvs/Trigger service (start, home, rehold, reset)",
    ("bresa_sim", "maze"): "the MuJoCo maze at 1 kHz, standing in for the Franka driver",
    ("bresa_sim", "probe-arena"): "how often minor-action noise carries a safe action into an obstacle",
    ("bresa_controller", "controller"): "the 1 kHz Cartesian impedance controller with the reflex",
    ("bresa_controller", "torque_guard"): "zero torque when the controller's commands go stale",
    ("bresa_controller", "preflight"): "check the live driver against franka.yaml (also: bresa preflight)",
}
"""One line per executable for ``bresa --help`` (one missing here: the first line of its module's docstring)."""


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


def add_set_argument(
    p: argparse.ArgumentParser, help: str | None, dest: str = "overrides", metavar: str = "KEY=VALUE"
) -> None:
    """``--set KEY=VALUE``, repeatable, into ``dest`` (a list): how every command that loads a config takes
    its overrides (``bresa_agent.overrides`` reads them)."""
    p.add_argument("--set", dest=dest, action="append", default=[], metavar=metavar, help=help)


def add_transport_arguments(p: argparse.ArgumentParser, transport_help: str, graph_timeout_then: str) -> None:
    """``--transport``, ``--action-timeout`` and ``--graph-timeout``, as ``bresa train`` and ``bresa evaluate``
    take them: ``transport_help`` says what ``ros`` does, ``graph_timeout_then`` what a graph that stops
    answering ends."""
    p.add_argument("--transport", choices=("inproc", "ros"), default="inproc", help=transport_help)
    p.add_argument(
        "--action-timeout",
        type=float,
        default=10.0,
        help="--transport ros: seconds to wait for an action's result before the episode fails",
    )
    p.add_argument(
        "--graph-timeout",
        type=float,
        default=60.0,
        help="--transport ros: seconds to wait for the sim and the controller to answer, at start "
        f"(exit 2) and at each reset: then {graph_timeout_then}",
    )


def executables(package: str) -> dict[str, object]:
    """The console scripts a package installs (its ``lib/<package>`` executables)."""
    try:
        eps = distribution(package).entry_points
    except PackageNotFoundError:
        return {}
    return {ep.name: ep for ep in eps if ep.group == "console_scripts" and ep.name != "bresa"}


def package_version() -> str:
    """The installed bresa_agent's version ("unknown" outside an install)."""
    try:
        return version("bresa_agent")
    except PackageNotFoundError:
        return "unknown"


def summary(package: str, name: str, entry) -> str:
    """The executable's line of ``bresa --help``: ``SUMMARIES``, else its module docstring's first line."""
    if (package, name) in SUMMARIES:
        return SUMMARIES[package, name]
    spec = importlib.util.find_spec(entry.value.split(":")[0])  # (its source, not an import: no torch)
    try:
        import ast

        with open(spec.origin, encoding="utf-8") as f:
            doc = ast.get_docstring(ast.parse(f.read())) or ""
    except (AttributeError, TypeError, OSError, SyntaxError):
        doc = ""
    return doc.strip().splitlines()[0] if doc.strip() else f"ros2 run {package} {name}"


def _usage() -> str:
    lines = [
        "usage: bresa <command> [args...]             (= ros2 run bresa_agent <command> [args...])",
        "       bresa <sim|controller> <command> [args...]",
        f"{'       bresa ' + '|'.join(SHORTCUTS) + ' [args...]':<45}(= bresa controller {'|'.join(SHORTCUTS)} ...)",
        "       bresa --version",
        "",
        "Bresa: a reflexive safe RL agent (training, evaluation, studies) and its ROS 2 graph.",
    ]
    for prefix, package in PACKAGES.items():
        table = executables(package)
        if not table:
            continue
        lead = "" if package == "bresa_agent" else f"{prefix} "
        lines += ["", f"{package} (ros2 run {package} <command>):"]
        for name in sorted(table):
            lines.append(f"  {lead + name:<26}{summary(package, name, table[name])}")
    lines += ["", "`bresa <command> --help` gives a command's options."]
    return "\n".join(lines)


def completion_parser(line: str) -> argparse.ArgumentParser:
    """The parser argcomplete completes ``line`` (a shell's COMP_LINE) from: the commands and, for the one
    being typed, its own parser where its module has a ``parser()`` (only that module is imported)."""
    try:
        words = shlex.split(line)[1:]
    except ValueError:  # (an open quote while typing)
        words = line.split()[1:]
    root = argparse.ArgumentParser(prog="bresa")
    root.add_argument("--version", action="version", version=f"bresa {package_version()}")
    commands = root.add_subparsers(dest="command")
    for prefix, package in PACKAGES.items():
        table = executables(package)
        if package == "bresa_agent":
            level, typed = commands, words[0] if words else None
        else:
            level = commands.add_parser(prefix, help=f"ros2 run {package} ...").add_subparsers(dest="executable")
            typed = words[1] if len(words) > 1 and words[0] == prefix else None
        for name, entry in sorted(table.items()):
            own = _own_parser(entry) if name == typed else None
            level.add_parser(
                name, help=summary(package, name, entry), parents=[own] if own else [], add_help=own is None
            )
    for name, package in SHORTCUTS.items():
        entry = executables(package).get(name)
        if entry is not None:
            own = _own_parser(entry) if words[:1] == [name] else None
            commands.add_parser(
                name, help=summary(package, name, entry), parents=[own] if own else [], add_help=own is None
            )
    return root


def _own_parser(entry) -> argparse.ArgumentParser | None:
    module = importlib.import_module(entry.value.split(":")[0])
    make = getattr(module, "parser", None)
    made = make() if callable(make) else None
    return made if isinstance(made, argparse.ArgumentParser) else None


def _complete() -> None:
    """Shell completion (``register-python-argcomplete bresa``), when argcomplete is installed; exits."""
    if "_ARGCOMPLETE" not in os.environ:
        return
    try:
        import argcomplete
    except ImportError:
        return
    argcomplete.autocomplete(completion_parser(os.environ.get("COMP_LINE", "bresa")))


def main(argv: Sequence[str] | None = None) -> int:
    if argv is None:
        _complete()
    args = list(sys.argv[1:] if argv is None else argv)
    if not args or args[0] in ("-h", "--help"):
        print(_usage(), file=sys.stdout if args else sys.stderr)  # (bare `bresa`: a usage error, as argparse's)
        return 0 if args else 2
    if args[0] == "--version":
        print(f"bresa {package_version()}")
        return 0
    package = SHORTCUTS.get(args[0], "bresa_agent")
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
    sys.argv = [f"bresa {name}", *args]
    return run_entry(f"bresa {name}", lambda: table[name].load()(args), exiting=argv is None)


def run_entry(prog: str, call, exiting: bool = False) -> int:
    """``call()``'s exit code, with the two ends no command should show as a traceback: a Ctrl-C that
    reached no handler of the command's (130, "interrupted", e.g. during its imports) and a file the
    system refused to write (1, one line naming the file and why: "no space left on device"); and a reader
    of its output that went away (``bresa faults --list | head``: 141, the shell's code for SIGPIPE, silent,
    as a C tool ends). With
    ``exiting`` (the process ends after it), a Ctrl-C after ``call()`` is ignored: it would land in the
    interpreter's exit (thread joins, atexit callbacks such as torch's), whose KeyboardInterrupt Python
    prints as a traceback, once the command's work is done."""
    from bresa_msgs_py.atomic_write import WriteFailed

    try:
        try:
            return int(call() or 0)
        finally:
            if exiting and threading.current_thread() is threading.main_thread():
                signal.signal(signal.SIGINT, signal.SIG_IGN)
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
    except WriteFailed as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 1
    except BrokenPipeError:
        if not _stdout_reader_gone():
            raise  # another pipe of the command's (to a child, a worker): its own failure, not the reader's
        # (stdout's buffer still holds what the reader never took: point it at /dev/null, or the
        # interpreter's flush at exit raises the same error again)
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141


def _stdout_reader_gone() -> bool:
    """Whether stdout is a pipe whose reading end is closed (``poll`` reports an error on its writing end)."""
    import select

    try:
        poll = select.poll()
        poll.register(sys.stdout.fileno(), select.POLLOUT)
        return any(events & select.POLLERR for _, events in poll.poll(0))
    except (OSError, ValueError):  # (no stdout, or not a file)
        return False


if __name__ == "__main__":
    sys.exit(main())
