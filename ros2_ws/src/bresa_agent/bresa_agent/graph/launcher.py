"""``bresa launch maze [key:=value ...] [--record FILE.mcap] [--keep-cores-awake]``: the graph without ``ros2 launch``.

Starts the processes of ``node_specs.nodes(config)`` (and the recorder with ``--record``) as separate
subprocesses, each as ``ros2 launch`` would run it: ``<executable> <arguments> --ros-args -r __node:=<name>
-p key:=value ...``, in the environment of the launcher with ROS_AUTOMATIC_DISCOVERY_RANGE defaulting to
LOCALHOST. Every output line of a child is printed prefixed with ``[<node name>]``. The launcher waits
for the agent to exit (or for Ctrl-C / SIGTERM, or for the simulator or the controller to die), then
stops the rest in order (agent, then simulator and controller, then the recorder): SIGINT, SIGTERM after
``SIGINT_TIMEOUT_S``, SIGKILL after ``SIGTERM_TIMEOUT_S`` more. It returns the agent's exit code (128 + the
signal for a signal; 1 if the simulator or the controller died first). Bad arguments exit 2 before
anything starts. ``--keep-cores-awake`` runs a SCHED_IDLE spinner on every core for as long as the graph
runs (``bresa_agent.graph.awake_cores``: on a VM the 1 kHz ticks can be late when a core halts between them;
a real-time host keeps its cores out of their idle states itself, so ``ros2 launch`` has no such option).
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from importlib.metadata import PackageNotFoundError, distribution
from pathlib import Path
from typing import IO, Callable, Sequence

from bresa_agent.graph import node_specs
from bresa_agent.graph.awake_cores import AwakeCores, available
from bresa_agent.graph.node_specs import GraphConfig, NodeSpec

GRAPHS: dict[str, Callable[[GraphConfig], list[NodeSpec]]] = {"maze": node_specs.nodes}
SIGINT_TIMEOUT_S = 10.0
SIGTERM_TIMEOUT_S = 5.0
USAGE = "usage: bresa launch maze [key:=value ...] [--record FILE.mcap] [--keep-cores-awake]"


def command(spec: NodeSpec) -> list[str]:
    """The command line of ``spec``: its console script run by this interpreter, then its arguments and
    ``--ros-args``. Works alike in a venv and in a colcon install tree (the package's metadata names the
    entry point). Raises LookupError naming the package and the executable when it is not installed."""
    try:
        scripts = {ep.name: ep for ep in distribution(spec.package).entry_points if ep.group == "console_scripts"}
    except PackageNotFoundError:
        raise LookupError(f"package {spec.package} is not installed") from None
    if spec.executable not in scripts:
        raise LookupError(
            f"package {spec.package} has no executable {spec.executable!r} "
            f"(it has: {', '.join(sorted(scripts)) or 'none'})"
        )
    module, _, func = scripts[spec.executable].value.partition(":")
    if not func:
        raise LookupError(
            f"entry point {spec.package} {spec.executable} = {scripts[spec.executable].value} names no function"
        )
    code = f"import sys; from {module.strip()} import {func.strip()} as main; sys.exit(main())"
    return [sys.executable, "-c", code, *spec.arguments, *node_specs.ros_arguments(spec)]


def child_environment(base: dict[str, str] | None = None) -> dict[str, str]:
    """The environment of every child: ours, ROS_AUTOMATIC_DISCOVERY_RANGE LOCALHOST unless set, unbuffered."""
    env = dict(os.environ if base is None else base)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env["PYTHONUNBUFFERED"] = "1"  # lines arrive as they are printed
    return env


@dataclass
class Child:
    """One running process: its node name, command and pump of its output."""

    name: str
    argv: list[str]
    process: subprocess.Popen | None = None
    pump: threading.Thread | None = None
    escalated: list[str] = field(default_factory=list)


class Supervisor:
    """Runs child processes, prefixes their output lines and stops them in stages."""

    def __init__(
        self,
        out: IO[str] | None = None,
        env: dict[str, str] | None = None,
        sigint_timeout: float = SIGINT_TIMEOUT_S,
        sigterm_timeout: float = SIGTERM_TIMEOUT_S,
    ) -> None:
        self.out = out or sys.stdout
        self.env = child_environment(env)
        self.sigint_timeout, self.sigterm_timeout = sigint_timeout, sigterm_timeout
        self.children: dict[str, Child] = {}
        self._lock = threading.Lock()

    def say(self, text: str) -> None:
        with self._lock:
            self.out.write(f"[launch] {text}\n")
            self.out.flush()

    def start(self, name: str, argv: list[str]) -> Child:
        """Start ``argv`` in its own process group (Ctrl-C reaches only the launcher, which forwards it)."""
        child = Child(name, argv)
        child.process = subprocess.Popen(
            argv,
            env=self.env,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        child.pump = threading.Thread(target=self._pump, args=(child,), name=f"pump-{name}", daemon=True)
        child.pump.start()
        self.children[name] = child
        self.say(f"started {name} (pid {child.process.pid})")
        return child

    def _pump(self, child: Child) -> None:
        prefix = f"[{child.name}] "
        for raw in iter(child.process.stdout.readline, b""):
            line = raw.decode("utf-8", errors="replace").rstrip("\r\n")
            with self._lock:
                self.out.write(prefix + line + "\n")
                self.out.flush()
        child.process.stdout.close()

    def _signal(self, child: Child, sig: int) -> None:
        try:
            os.killpg(child.process.pid, sig)  # the group: the node and whatever it started
        except (ProcessLookupError, PermissionError):
            pass

    def stop(self, names: Sequence[str]) -> None:
        """SIGINT the running ``names`` together, then SIGTERM, then SIGKILL those still running."""
        running = [self.children[n] for n in names if n in self.children and self.children[n].process.poll() is None]
        for sig, timeout in (
            (signal.SIGINT, self.sigint_timeout),
            (signal.SIGTERM, self.sigterm_timeout),
            (signal.SIGKILL, None),
        ):
            running = [c for c in running if c.process.poll() is None]
            if not running:
                break
            for child in running:
                if sig != signal.SIGINT:
                    child.escalated.append(signal.Signals(sig).name)
                    self.say(f"{child.name} still running: {signal.Signals(sig).name}")
                self._signal(child, sig)
            deadline = None if timeout is None else time.monotonic() + timeout
            for child in running:
                try:
                    child.process.wait(None if deadline is None else max(0.0, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    pass
        for name in names:
            child = self.children.get(name)
            if child is not None and child.pump is not None:
                child.pump.join(timeout=2.0)

    def run(
        self,
        children: Sequence[tuple[str, list[str]]],
        main: str,
        required: Sequence[str] = (),
        after: Sequence[str] = (),
    ) -> int:
        """Start ``children`` (name, argv) in order, wait for ``main`` to exit (or a signal, or one of
        ``required`` to exit first), then stop ``main``, the others, and last ``after``. Returns ``main``'s
        exit code (128 + signal number when it or the launcher was stopped by a signal; 1 when a required
        child ended first)."""
        received: list[int] = []

        def on_signal(signum, _frame):
            received.append(signum)

        previous = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
        failed = None
        try:
            for name, argv in children:
                self.start(name, argv)
                if received:
                    break
            main_child = self.children.get(main)
            while not received and main_child is not None and main_child.process.poll() is None:
                failed = next(
                    (n for n in required if n in self.children and self.children[n].process.poll() is not None), None
                )
                if failed:
                    self.say(
                        f"{failed} exited with code {self.children[failed].process.returncode} before {main}; "
                        "stopping the graph"
                    )
                    break
                time.sleep(0.05)
            if received:
                self.say(f"{signal.Signals(received[0]).name}: stopping the graph")
        finally:
            try:
                others = [n for n in self.children if n != main and n not in after]
                self.stop([main])
                self.stop(others)
                self.stop([n for n in after if n in self.children])
            finally:
                for sig, handler in previous.items():
                    signal.signal(sig, handler)
        if received:
            return 128 + received[0]
        if failed:
            return 1
        code = self.children[main].process.returncode
        return 128 - code if code < 0 else code


def _parse(argv: Sequence[str]) -> tuple[str, GraphConfig, Path | None, bool]:
    """(graph name, config, recording path, keep cores awake); ValueError with the message for bad arguments."""
    if not argv:
        raise ValueError("no graph named")
    name, rest = argv[0], list(argv[1:])
    if name not in GRAPHS:
        raise ValueError(f"unknown graph {name!r}; known: {', '.join(GRAPHS)}")
    record, assignments, awake = None, [], False
    while rest:
        arg = rest.pop(0)
        if arg == "--keep-cores-awake":
            if (why := available()) is not None:
                raise ValueError(f"--keep-cores-awake: {why}")
            awake = True
        elif arg == "--record" or arg.startswith("--record="):
            value = arg.partition("=")[2] if "=" in arg else (rest.pop(0) if rest else "")
            if not value or value.startswith("-"):
                raise ValueError("--record needs a file name (FILE.mcap)")
            record = Path(value)
        elif arg.startswith("-"):
            raise ValueError(f"unknown option {arg!r}")
        else:
            assignments.append(arg)
    config = GraphConfig.from_arguments(assignments)
    if record is not None:
        if record.suffix != ".mcap":
            raise ValueError(f"--record {record}: the file must end in .mcap")
        if record.exists():
            raise ValueError(f"--record {record} exists; remove it or record to another file")
    return name, config, record, awake


def _help() -> str:
    fields = ", ".join(f"{f}:=..." for f in GraphConfig.keys())
    return (
        f"{USAGE}\n\nStarts the simulator, the controller and the agent (and with --record, a recorder of every "
        f"topic)\nas separate processes; exits with the agent's exit code. mode:=robot starts no simulator: the "
        f"controller and\nthe agent against the robot's driver, with franka.yaml and franka_agent.yaml. "
        f"--keep-cores-awake: a SCHED_IDLE\nspinner on every core while the graph runs, so that no core halts "
        f"between the 1 kHz ticks.\n\n"
        f"arguments: {fields},\n"
        "  set:=section.key=value (repeatable), topics.<key>:=/name, sim.<param>:=v, controller.<param>:=v, "
        "agent.<param>:=v"
    )


def main(argv: Sequence[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    if args and args[0] in ("-h", "--help"):
        print(_help())
        return 0
    try:
        name, config, record, awake = _parse(args)
        specs = GRAPHS[name](config)
        if record is not None:
            specs = [node_specs.recorder(config, str(record)), *specs]  # first: it hears the graph from the start
        commands = [(spec.name, command(spec)) for spec in specs]
    except (ValueError, LookupError) as err:
        print(f"bresa launch: {err}\n{USAGE}", file=sys.stderr)
        return 2
    # the torque guard stops after the controller (its last zero follows the controller's last command)
    after = [s.name for s in specs if s.name == node_specs.GUARD] + (
        [node_specs.RECORDER] if record is not None else []
    )
    required = [s.name for s in specs if s.name not in (node_specs.AGENT, node_specs.RECORDER)]
    with AwakeCores() if awake else contextlib.nullcontext():
        code = Supervisor().run(commands, main=node_specs.AGENT, required=required, after=after)
    checkpoints = bool(config.run) or any(Path(config.out).glob("seed_*/checkpoint.pt"))
    if code in (1, 130) and not config.resume and checkpoints:  # stopped at a checkpoint: how to go on here
        print("[launch] to continue: the same command with resume:=true", file=sys.stderr)
    return code


if __name__ == "__main__":
    sys.exit(main())
