"""The node graph under faults: hostile messages on every topic its nodes subscribe to while it runs,
damaged critic updates to a running controller, and joint states whose stamp jumps back or ahead in real
time (the nodes killed in mid-action: ``faults.graph_kills``).

The graph is started as ``bresa launch maze`` starts it (``node_specs.nodes``, ``launcher.command``: the same
processes and parameters), each process with its own log, on the catalogue's DDS domain, with a small maze
training as the agent (``SMALL_MAZE``). The client that does the harm is ``faults.hostile_node``."""

from __future__ import annotations

import json
import re
import signal
import sys
from pathlib import Path
from typing import Any, Callable

import numpy as np

from bresa_agent.faults import Context, Fault, Row
from bresa_agent.faults.procs import Started, no_traceback, wait_for

SMALL_MAZE = (
    "offline.n_tuples=60",
    "agent.pretrain_steps=5",
    "agent.batch_size=16",
    "agent.hidden=[16,16]",
    "agent.learning_starts=2",
    "env.horizon=10",
    "env.force_limit=1000.0",
    "agent.eps_safe=0.99",
)
"""Seconds of maze training through the graph (the tests' SMALL_MAZE_RUN): tiny networks and data; a force
limit and a threshold at which neither the constraint nor the reflex ends the actions."""
EFFORT = "/joint_group_effort_controller/commands"
GUARD_IN, GUARD_OUT = "/bresa_faults/guard_in", "/bresa_faults/guard_out"
"""A torque guard beside the sim's graph, on topics of its own: hostile messages at its input, a watch on its output."""
START_TIMEOUT_S = 240.0
HOSTILE_LIMIT = 1e300
"""A command the sim took of at least this much is the client's own (its huge variant), not the controller's."""


class Graph:
    """The graph's processes, by role, each a ``Started`` with its log in ``d``."""

    def __init__(self, ctx: Context, d: Path) -> None:
        self.ctx, self.d = ctx, d
        self.procs: dict[str, Started] = {}

    def start(self, key: str, spec) -> Started:
        from bresa_agent.graph.launcher import command

        self.procs[key] = Started(command(spec), self.d / f"{key}.log", self.ctx.domain, stdout_too=True)
        return self.procs[key]

    def log(self, key: str) -> str:
        return self.procs[key].text()

    def wait_log(self, key: str, pattern: str, timeout: float = START_TIMEOUT_S) -> None:
        wait_for(
            lambda: re.search(pattern, self.log(key)) is not None,
            timeout,
            f"{pattern!r} in {key}'s log",
            list(self.procs.values()),
        )

    def start_client(self, plan: Path, key: str = "client") -> Started:
        """The hostile client (``faults.hostile_node``) with ``plan``."""
        cmd = [sys.executable, "-m", "bresa_agent.faults.hostile_node", str(plan)]
        self.procs[key] = Started(cmd, self.d / f"{key}.log", self.ctx.domain, stdout_too=True)
        return self.procs[key]

    def stop(self, timeout: float = 30.0) -> dict[str, int | None]:
        """SIGINT to every process still running, SIGKILL after ``timeout``; the exit codes (None: killed)."""
        for proc in self.procs.values():
            if proc.alive():
                proc.signal(signal.SIGINT, group=True)
        codes: dict[str, int | None] = {}
        for key, proc in self.procs.items():
            try:
                codes[key] = proc.wait(timeout)
            except TimeoutError:
                codes[key] = None
            proc.kill_group()
        return codes


def maze_graph(d: Path, mode: str, **kwargs: Any):
    """The sim, controller and agent NodeSpecs of a small maze training through the graph."""
    from bresa_agent.graph.node_specs import GraphConfig, nodes

    config = GraphConfig(mode=mode, out=str(d / "run"), sets=SMALL_MAZE, **{"episodes": 500, **kwargs})
    return nodes(config)


TARGETS = (
    # topic, type, QoS, the node that subscribes, how its rejections are counted, the variants it takes by design
    ("/joint_states", "sensor_msgs/msg/JointState", "sensor", "controller", ("stats", "joint_state"), ()),
    ("/ft_sensor/wrench", "geometry_msgs/msg/WrenchStamped", "sensor", "controller", ("stats", "wrench"), ()),
    (
        "/bresa/action",
        "bresa_interfaces/msg/ActionCommand",
        "event",
        "controller",
        ("log", r"action rejected: (?!Bresa)"),
        (),
    ),
    (
        "/bresa/critic",
        "bresa_interfaces/msg/CriticUpdate",
        "critic",
        "controller",
        ("log", "critic update rejected"),
        (),
    ),
    (EFFORT, "std_msgs/msg/Float64MultiArray", "sensor", "sim", ("stats", None), ("huge",)),
    ("/sim/perturbation", "geometry_msgs/msg/WrenchStamped", "event", "sim", ("log", "perturbation rejected"), ()),
    ("/bresa/reflex", "bresa_interfaces/msg/ReflexEvent", "event", "agent", ("log", "reflex event rejected"), ()),
    (
        "/bresa/action_result",
        "bresa_interfaces/msg/ActionResult",
        "event",
        "agent",
        ("log", "action result rejected"),
        (),
    ),
    (GUARD_IN, "std_msgs/msg/Float64MultiArray", "sensor", "guard", ("guard", None), ()),
)
REACHED = 0.25
"""Share of the hostile messages that must reach the node and be rejected there. The rest never reach it: a
newer message replaced them in the reader's KEEP_LAST queue before it took them (the QoS's design: on the 1 kHz
streams the sim's next state or the controller's next command, depth 1; on the event topics a burst beyond
depth 10 while the node was busy). The node's contract rejects every variant (``test_faults``), so the count
is how many were put to it."""


def _flood_session(ctx: Context) -> dict[str, Any]:
    """The realtime graph, a torque guard beside it, and the client's hostile messages; what each saw."""
    from bresa_agent.graph.node_specs import GUARD, NodeSpec

    d = ctx.scratch("graph_hostile")
    sim, controller, agent = maze_graph(
        d,
        "realtime",
        sim_params={"stats_path": str(d / "sim.json")},
        controller_params={"stats_path": str(d / "controller.json")},
    )
    guard = NodeSpec(
        "bresa_controller",
        "torque_guard",
        GUARD,
        {"use_sim_time": False, "input_topic": GUARD_IN, "output_topic": GUARD_OUT},
        [],
    )
    g = Graph(ctx, d)
    seconds, rate = ctx.trials(5.0, 30.0), 200.0
    try:
        g.start("sim", sim)
        g.start("controller", controller)
        g.start("guard", guard)
        g.wait_log("controller", "controller up")
        g.start("agent", agent)
        g.wait_log("controller", r"critic version \d+ loaded")  # the agent pretrained: its episodes run
        plan = {
            "targets": [{"topic": t[0], "type": t[1], "qos": t[2]} for t in TARGETS],
            "watch": [EFFORT, GUARD_OUT],
            "rate": rate,
            "seconds": seconds,
            "baseline_s": 2.0,
            "match_s": 1.5,
            "out": str(d / "client.json"),
            "inject": {"shifts_s": [-1.0, 1.0], "count": ctx.trials(10, 40), "every_s": 0.05},
            "critic_updates": _damaged_critics(ctx, d),
        }
        (d / "plan.json").write_text(json.dumps(plan))
        client = g.start_client(d / "plan.json")
        code = client.wait(seconds + 120)
        if code != 0:
            raise RuntimeError(f"the hostile client exited {code}: {client.text()[-400:]!r}")
        alive = {k: p.alive() for k, p in g.procs.items() if k != "client"}
    finally:
        codes = g.stop()
    logs = {k: g.log(k) for k in g.procs}
    return {
        "alive": alive,
        "codes": codes,
        "logs": logs,
        "client": json.loads((d / "client.json").read_text()),
        "sim": json.loads((d / "sim.json").read_text()),
        "controller": json.loads((d / "controller.json").read_text()),
        "seconds": seconds,
        "rate": rate,
    }


def _damaged_critics(ctx: Context, d: Path) -> list[tuple[str, int]]:
    """Two damaged copies of a critic the controller would load (truncated, and 16 bytes inverted), as
    updates of a version above the agent's."""
    from bresa_agent.faults.damage import critic_file, damage

    rng = np.random.default_rng([ctx.seed, 7])
    updates = []
    for k, how in enumerate(("truncated", "corrupted")):
        path = d / f"critic_{how}.pt"
        path.write_bytes(critic_file(ctx).read_bytes())
        damage(path, how, rng)
        updates.append((str(path), 2**62 + k))  # (the agent numbers its exports by the clock)
    return updates


def _rejected(s: dict[str, Any], node: str, how: tuple[str, str | None]) -> int:
    kind, key = how
    if kind == "stats":
        return int(s["sim"]["rejected"]) if node == "sim" else int(s["controller"]["rejected"][key])
    if kind == "guard":
        found = re.search(r"(\d+) commands forwarded, (\d+) rejected", s["logs"]["guard"])
        return int(found.group(2)) if found else -1
    return len(re.findall(key, s["logs"][node]))


RATE_KEPT = 0.1
"""The tick rate under the hostile messages, as a share of the quiet one before them, below which the graph
counts as stalled. The row reports both rates; it holds the graph only to going on: on a shared 2-core machine
the rate under a flood follows the machine's load (the client, the nodes' rejections), and the finite torques
the sim takes by design (as the driver does) drive the arm to its limits, which may cost its physics more."""
CLEAN_EXIT = {"sim": 0, "controller": 0, "guard": 0, "agent": 130}
"""Each process's exit code when the catalogue stops the graph with SIGINT at the end (the agent's: a
training interrupted by Ctrl-C)."""


def hostile_on(topic: str) -> Callable[[Context], Row]:
    _, type_name, qos_name, node, how, taken = next(t for t in TARGETS if t[0] == topic)

    def fault(ctx: Context) -> Row:
        from bresa_agent.faults.hostile_messages import VARIANTS, leaf_count

        s = ctx.once("graph/hostile", lambda: _flood_session(ctx))
        sent = s["client"]["sent"][topic]
        per_variant = sent / len(VARIANTS)
        due = sent - per_variant * len(taken)  # the ones the node must refuse
        rejected = _rejected(s, node, how)
        share = REACHED
        problems = [
            *([] if s["alive"].get(node) else [f"the {node} died"]),
            *([] if s["codes"].get(node) == CLEAN_EXIT[node] else [f"the {node} exited {s['codes'].get(node)}"]),
            *([] if no_traceback(s["logs"][node]) else [f"a traceback in the {node}'s log"]),
            *([] if share * due <= rejected <= due else [f"{rejected} rejected of the {due:.0f} due"]),
        ]
        from bresa_agent.faults.hostile_node import _type

        fields = leaf_count(_type(type_name))
        takes = (
            f"; the {', '.join(taken)} one taken by design (a finite 7-vector, as franka_ros2's effort controller takes it)"
            if taken
            else ""
        )
        return Row(
            "",
            f"{sent} {type_name.split('/')[-1]} messages with every field ({fields}) hostile "
            f"({', '.join(v.name for v in VARIANTS)}) on {topic} at {s['rate'] / len(TARGETS):.0f}/s, "
            f"while the realtime graph trains",
            sent,
            f"the {node} rejects each{takes} (at least {share:.0%} reach it), "
            "lives on, exits cleanly at the end, no traceback",
            f"{rejected} rejected; "
            + ("; ".join(problems) if problems else f"the {node} alive, exit {s['codes'].get(node)}"),
            not problems,
        )

    return fault


def _rate(times_ns, window) -> float:
    t = np.asarray(times_ns, dtype=np.int64)
    lo, hi = window
    return float(((t >= lo) & (t < hi)).sum() / max((hi - lo) * 1e-9, 1e-9))


def graph_under_hostiles(ctx: Context) -> Row:
    s = ctx.once("graph/hostile", lambda: _flood_session(ctx))
    client = s["client"]
    effort, guard_out = client["watch"][EFFORT], client["watch"][GUARD_OUT]
    taken = [t for t, tau in s["sim"]["commands"] if tau < HOSTILE_LIMIT]  # the controller's, as the sim took them
    before, during = _rate(taken, client["baseline_ns"]), _rate(taken, client["flood_ns"])
    crashed = [k for k, alive in s["alive"].items() if not alive]
    problems = [
        *([f"{', '.join(crashed)} died"] if crashed else []),
        *([f"{effort['malformed']} malformed commands"] if effort["malformed"] else []),
        *([f"{effort['over_limit']} commands beyond the torque limits"] if effort["over_limit"] else []),
        *([f"the guard forwarded {guard_out['hostile_seen']} hostile commands"] if guard_out["hostile_seen"] else []),
        *([] if during >= RATE_KEPT * before else [f"the graph stalled: below {RATE_KEPT:.0%} of the quiet tick rate"]),
    ]
    total = sum(client["sent"].values())
    return Row(
        "",
        f"{total} hostile messages on {len(TARGETS)} topics at {s['rate']:.0f}/s for {s['seconds']:.0f} s "
        "while the realtime graph trains (sim, controller, agent, a torque guard)",
        total,
        "no process crashes; every controller command 7 finite torques within the FR3's limits; the guard "
        f"forwards none of them; the graph ticks on (commands the arm takes per second, quiet and under the "
        f"messages: at least {RATE_KEPT:.0%} of the quiet rate)",
        f"crashes {len(crashed)}; controller commands watched {len(effort['times_ns'])}: malformed "
        f"{effort['malformed']}, beyond the limits {effort['over_limit']} (largest {effort['max_share_of_limit']:.0%} "
        f"of a limit); the guard forwarded {guard_out['hostile_seen']}; ticks {before:.0f}/s quiet, {during:.0f}/s "
        f"under the messages" + (f"; {'; '.join(problems)}" if problems else ""),
        not problems,
    )


def clock_jumps(ctx: Context) -> Row:
    s = ctx.once("graph/hostile", lambda: _flood_session(ctx))
    injected = s["client"]["injected"]
    total = sum(injected.values())
    stale, breaks = s["controller"]["stale_states"], s["controller"]["state_breaks"]
    effort = s["client"]["watch"][EFFORT]
    problems = [
        *([] if s["alive"].get("controller") else ["the controller died"]),
        *([] if REACHED * total <= stale else [f"{stale} answered with zero torque of {total}"]),
        *([] if breaks == 0 else [f"{breaks} breaks of the state stream"]),
        *([] if not (effort["malformed"] or effort["over_limit"]) else ["commands beyond the limits"]),
    ]
    return Row(
        "",
        "copies of the graph's newest joint state stamped 1 s back ("
        + str(injected.get("-1.0", 0))
        + ") and 1 s ahead ("
        + str(injected.get("1.0", 0))
        + ") injected, 50 ms apart, into the realtime graph's /joint_states",
        total,
        f"each that reaches the controller (at least {REACHED:.0%}: KEEP_LAST 1 beside the sim's 1 kHz) is "
        "older or newer than max_state_age: zero torque for it; the stream is not broken (no action ends); "
        "the torques within the limits",
        f"{stale} states answered with zero torque, {breaks} breaks, the controller "
        + ("alive" if s["alive"].get("controller") else "dead")
        + (f"; {'; '.join(problems)}" if problems else ""),
        not problems,
    )


def damaged_critic_updates(ctx: Context) -> Row:
    s = ctx.once("graph/hostile", lambda: _flood_session(ctx))
    sent = s["client"]["critic_updates"]
    kept = s["logs"]["controller"].count("keeping the previous critic")
    problems = [
        *([] if kept == sent else [f"{kept} of {sent} refused"]),
        *([] if s["alive"].get("controller") else ["the controller died"]),
        *([] if no_traceback(s["logs"]["controller"]) else ["a traceback"]),
    ]
    return Row(
        "",
        "critic updates on /bresa/critic (version above the agent's) naming a truncated and a corrupted copy "
        "of a critic, to the running controller",
        sent,
        "each refused, naming the file; the controller keeps its previous critic and runs on",
        f"{kept} refused, keeping the previous critic" + (f"; {'; '.join(problems)}" if problems else ""),
        not problems,
    )


FAULTS = [
    *[Fault(f"hostile messages on {t[0]} ({t[3]})", hostile_on(t[0]), "messages") for t in TARGETS],
    Fault("the graph under hostile messages", graph_under_hostiles, "messages"),
    Fault("damaged critic updates to a running controller", damaged_critic_updates, "damage"),
    Fault("clock: joint-state stamps 1 s back or ahead (realtime)", clock_jumps, "clock"),
]
