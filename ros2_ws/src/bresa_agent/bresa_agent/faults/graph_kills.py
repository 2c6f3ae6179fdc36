"""The node graph's processes killed in mid-action (the agent, the sim, the controller on the robot path
behind the torque guard) and the lockstep clock's joint-state stamps that jump back or ahead.

The graph is started as ``bresa launch maze`` starts it (``graph_faults.Graph``, ``maze_graph``), on the
catalogue's DDS domain, with a small maze training as the agent."""

from __future__ import annotations

import dataclasses
import json
import re
import signal
import sys
import time
from typing import Any

import numpy as np

from bresa_agent.faults import Context, Fault, Row
from bresa_agent.faults.graph_faults import START_TIMEOUT_S, Graph, maze_graph
from bresa_agent.faults.procs import Started, no_traceback, wait_for

LIMIT_ANY_JOINT = 87.0
"""Nm: the largest joint torque limit of the FR3 (joints 1-4); the sim's record keeps each command's largest |tau|."""
ACTION_TIMEOUT_S = 3.0
AFTER_AGENT_KILL_S = 2.0


def _kill_session(ctx: Context) -> dict[str, Any]:
    """The lockstep graph training a few episodes: the sim killed in mid-episode and started again, then the
    agent killed in mid-action and resumed, then joint states stamped 1 s back and ahead; what each saw."""
    d = ctx.scratch("graph_kills")
    episodes = 5
    sim, controller, agent = maze_graph(
        d,
        "lockstep",
        episodes=episodes,
        sim_params={"stats_path": str(d / "sim.json")},
        controller_params={"stats_path": str(d / "controller.json")},
    )
    more = ["--action-timeout", str(ACTION_TIMEOUT_S), "--set", "checkpoint_every=1"]
    agent = dataclasses.replace(agent, arguments=[*agent.arguments, *more])
    g = Graph(ctx, d)
    seen: dict[str, Any] = {"episodes": episodes}
    episode_lines = re.compile(r"episode \d+:")
    try:
        g.start("sim", sim)
        g.start("controller", controller)
        g.wait_log("controller", "controller up")
        g.start("agent", agent)
        g.wait_log("controller", r"critic version \d+ loaded")  # its episodes run: actions back to back
        time.sleep(0.5)
        g.procs["sim"].signal(signal.SIGKILL, group=True)
        time.sleep(ACTION_TIMEOUT_S + 2.0)  # the running action cannot finish: its result times out
        seen["after_sim_kill"] = {k: g.procs[k].alive() for k in ("controller", "agent")}
        done = len(episode_lines.findall(g.log("agent")))
        g.start("sim2", dataclasses.replace(sim, parameters={**sim.parameters, "stats_path": str(d / "sim2.json")}))
        wait_for(
            lambda: len(episode_lines.findall(g.log("agent"))) > done,
            START_TIMEOUT_S,
            "an episode on the new sim",
            [g.procs[k] for k in ("sim2", "controller", "agent")],
        )
        time.sleep(0.5)  # in mid-action
        seen["agent_killed_ns"] = time.time_ns()
        g.procs["agent"].signal(signal.SIGKILL, group=True)
        time.sleep(AFTER_AGENT_KILL_S)  # the action it sent runs to its end, then the controller holds
        seen["after_agent_kill"] = {k: g.procs[k].alive() for k in ("sim2", "controller")}
        seen["agent_back_ns"] = time.time_ns()
        loaded = len(re.findall(r"critic version \d+ loaded", g.log("controller")))
        g.start("agent2", dataclasses.replace(agent, arguments=[*agent.arguments, "--resume"]))
        wait_for(
            lambda: len(re.findall(r"critic version \d+ loaded", g.log("controller"))) > loaded,
            START_TIMEOUT_S,
            "the resumed agent's critic",
            [g.procs[k] for k in ("sim2", "controller", "agent2")],
        )
        breaks_before = len(re.findall(r"the actions end, re-holding", g.log("controller")))
        plan = {"targets": [], "watch": [], "match_s": 1.0, "out": str(d / "clock.json")}
        plan["inject"] = {"shifts_s": [-1.0, 1.0], "count": ctx.trials(3, 10), "every_s": 0.3}
        (d / "clock_plan.json").write_text(json.dumps(plan))
        client = g.start_client(d / "clock_plan.json", "clock")
        client.wait(120)
        seen["clock"] = json.loads((d / "clock.json").read_text())["injected"]
        seen["clock_breaks"] = len(re.findall(r"the actions end, re-holding", g.log("controller"))) - breaks_before
        seen["agent_code"] = g.procs["agent2"].wait(START_TIMEOUT_S)
    finally:
        codes = g.stop()
    seen.update(codes=codes, logs={k: g.log(k) for k in g.procs})
    seen["sim"] = json.loads((d / "sim2.json").read_text()) if (d / "sim2.json").is_file() else {"commands": []}
    seen["rows"] = (d / "run" / "seed_0" / "episodes.csv").read_text().splitlines()[1:]
    return seen


def agent_killed(ctx: Context) -> Row:
    s = ctx.once("graph/kills", lambda: _kill_session(ctx))
    t = s["agent_killed_ns"]
    after = [tau for ns, tau in s["sim"]["commands"] if t <= ns < s["agent_back_ns"]]
    problems = [
        *[f"the {k} died" for k, alive in s["after_agent_kill"].items() if not alive],
        *([] if after else ["no command reached the arm after the kill"]),
        *([] if all(tau <= LIMIT_ANY_JOINT for tau in after) else ["a command beyond the torque limits"]),
        *([] if s.get("agent_code") == 0 else [f"the resumed training exited {s.get('agent_code')}"]),
        *([] if len(s["rows"]) == s["episodes"] else [f"{len(s['rows'])} of {s['episodes']} episodes"]),
        *([] if no_traceback(s["logs"]["controller"]) else ["a traceback in the controller"]),
    ]
    return Row(
        "",
        "SIGKILL to the agent (`bresa train --transport ros`) in mid-action of the lockstep graph, then the same "
        "command with --resume",
        1,
        "the sim and the controller live on; the arm gets the controller's torques (the action to its end, then "
        "the hold), finite and within the limits; the resumed training finishes",
        f"{len(after)} commands to the arm in the {AFTER_AGENT_KILL_S:g} s after the kill, largest |tau| "
        f"{max(after, default=0.0):.1f} Nm; the resumed training exited {s.get('agent_code')} with "
        f"{len(s['rows'])} episodes" + (f"; {'; '.join(problems)}" if problems else ""),
        not problems,
    )


def sim_killed(ctx: Context) -> Row:
    s = ctx.once("graph/kills", lambda: _kill_session(ctx))
    failed = [row for row in s["rows"] if "no action result" in row]
    problems = [
        *[f"the {k} died" for k, alive in s["after_sim_kill"].items() if not alive],
        *([] if failed else ["no episode ended failed"]),
        *([] if s.get("agent_code") == 0 else [f"the training exited {s.get('agent_code')}"]),
        *([] if len(s["rows"]) == s["episodes"] else [f"{len(s['rows'])} of {s['episodes']} episodes"]),
        *([] if no_traceback(s["logs"]["agent"] + s["logs"]["agent2"]) else ["a traceback in the agent"]),
    ]
    return Row(
        "",
        f"SIGKILL to the sim in mid-episode of the lockstep graph; {ACTION_TIMEOUT_S + 2:g} s later a new sim",
        1,
        f"the running action's result times out ({ACTION_TIMEOUT_S:g} s): that episode ends failed, with its "
        "error; the controller and the agent live on; the training finishes on the new sim",
        f"{len(failed)} episode(s) failed with 'no action result', {len(s['rows'])} episodes in all, the training "
        f"exited {s.get('agent_code')}" + (f"; {'; '.join(problems)}" if problems else ""),
        not problems,
    )


def clock_breaks(ctx: Context) -> Row:
    s = ctx.once("graph/kills", lambda: _kill_session(ctx))
    injected = s["clock"]
    problems = [
        *([] if sum(v for k, v in injected.items() if k != "no state for 10 s") else ["no state injected"]),
        *([] if "no state for 10 s" not in injected else ["the graph published no state for 10 s"]),
        *([] if s["clock_breaks"] >= 2 else [f"{s['clock_breaks']} breaks"]),
        *([] if s.get("agent_code") == 0 else [f"the training exited {s.get('agent_code')}"]),
    ]
    return Row(
        "",
        f"copies of the lockstep graph's newest joint state stamped 1 s back ({injected.get('-1.0', 0)}) and 1 s "
        f"ahead ({injected.get('1.0', 0)}) injected, 0.3 s apart, while it trains",
        sum(injected.values()),
        "each that reaches the controller breaks the state stream (max_state_gap): the running action ends with an "
        "error and the controller re-holds (the jump and the return: two breaks each); the training goes on",
        f"{s['clock_breaks']} breaks, the training exited {s.get('agent_code')}"
        + (f"; {'; '.join(problems)}" if problems else ""),
        not problems,
    )


ZERO_WITHIN_S = 0.010
"""The robot path's budget from a dead controller to zero torque at the effort controller (docs/robot.md)."""


def _host_lag(commands, t_fault: int) -> float:
    """s: how late this host delivered the 1 kHz commands in the second before the fault (the longest gap
    between two the sim took, less the 1 ms tick): on a loaded machine every path, the guard's included, runs
    this much late (``test_graph_torque_guard.host_lag``)."""
    arrivals = np.array([t for t, _ in commands if t_fault - 1_000_000_000 <= t <= t_fault], dtype=np.int64)
    return max(0.0, float(np.diff(arrivals).max()) * 1e-9 - 0.001) if len(arrivals) > 1 else 0.0


def _guard_trial(ctx: Context, k: int) -> tuple[bool, str]:
    """The robot path against the sim's franka_ros2 profile (its effort input holds the last command for
    ever): controller -> torque guard -> effort controller; an action, SIGKILL to the controller in mid-action.
    The controller reads the driver's topics through ``faults.link``, the network to its host (why: there)."""
    from bresa_agent.faults import link
    from bresa_msgs_py.share import config_file

    d = ctx.scratch(f"graph_guard_{k}")
    g = Graph(ctx, d)
    sim = [
        "maze",
        "profile:=franka_ros2",
        "mode:=realtime",
        "randomize_spheres:=false",
        f"stats_path:={d / 'sim.json'}",
        "thread_priority:=80",  # SCHED_FIFO (where allowed), as the robot's controller manager runs
    ]
    controller = [
        "controller",
        "--params-file",
        str(config_file("bresa_controller", "franka.yaml")),
        "dry_run:=false",
        "reflex:=false",
        "thread_priority:=0",
        "max_state_age:=0.0",
        "max_wrench_age:=0.0",
        "speed:=0.01",
        "action_time:=10.0",
        "force_limit:=1000.0",
        *link.CONTROLLER_REMAP,  # the driver's topics through the link: the sim never sends to the killed process
    ]
    try:
        guard = ["torque_guard", "thread_priority:=80"]  # SCHED_FIFO as on the robot's PC (where it is allowed)
        for key, args in (("sim", sim), ("guard", guard), ("controller", controller)):
            g.procs[key] = Started(_node_command(*args), d / f"{key}.log", ctx.domain, stdout_too=True)
            if key == "sim":
                cmd = [sys.executable, "-m", "bresa_agent.faults.link"]
                g.procs["link"] = Started(cmd, d / "link.log", ctx.domain, stdout_too=True)
        g.wait_log("controller", "controller up")
        g.wait_log("guard", "torque guard up")
        time.sleep(2.0)  # the hold's torques reach the arm
        plan = {"targets": [], "watch": [], "match_s": 1.0, "out": str(d / "client.json")}
        plan["actions"] = [[1, 0.03, 0.0, 1000.0, 1000.0]]
        (d / "plan.json").write_text(json.dumps(plan))
        g.start_client(d / "plan.json").wait(60)
        time.sleep(1.5)  # the action runs (3 cm at 1 cm/s)
        t_fault = time.time_ns()
        g.procs["controller"].signal(signal.SIGKILL, group=True)
        time.sleep(3.0)
        g.procs["sim"].signal(signal.SIGINT, group=True)  # (its record of the commands is written at its exit)
        g.procs["sim"].wait(30)
    finally:
        g.stop()
    commands = json.loads((d / "sim.json").read_text())["commands"]
    return _judge_guard(commands, t_fault)


def _judge_guard(commands, t_fault: int) -> tuple[bool, str]:
    moving = [tau for t, tau in commands if t_fault - 500_000_000 <= t < t_fault]
    nonzero = [i for i, (_, tau) in enumerate(commands) if tau != 0.0]
    if not moving or max(moving) <= 1e-3:
        return False, "no action was running at the kill"
    last = nonzero[-1]
    if last + 1 >= len(commands):
        return False, f"no zero after the last torque ({commands[last][1]:.2f} Nm): it stays on the arm"
    latency, lag = (commands[last + 1][0] - t_fault) * 1e-9, _host_lag(commands, t_fault)
    ok = latency <= ZERO_WITHIN_S + lag and latency <= 0.1
    return ok, f"zero {1e3 * latency:.1f} ms after the kill (host lag {1e3 * lag:.1f} ms), then zero"


def _node_command(executable: str, *params: str) -> list[str]:
    """``ros2 run``'s command line of a graph executable with ``-p`` parameters (``--params-file`` passes on)."""
    from bresa_agent.faults.procs import BIN

    args = [str(BIN / executable), "--ros-args"]
    it = iter(params)
    for p in it:
        args += [p, next(it)] if p == "--params-file" else ["-p", p]
    return args


def controller_killed(ctx: Context) -> Row:
    n = ctx.trials(1, 3)
    outcomes = [_guard_trial(ctx, k) for k in range(n)]
    passed = sum(ok for ok, _ in outcomes)
    return Row(
        "",
        "SIGKILL to the controller in mid-action on the robot path (controller -> torque guard -> the sim's "
        "franka_ros2 profile, whose effort input holds the last command for ever, as JointGroupEffortController)",
        n,
        f"the arm's torque zero within {1e3 * ZERO_WITHIN_S:g} ms of the kill (plus the lateness this host shows "
        "just before it) and zero from then on",
        f"{passed}/{n}: " + "; ".join(why for _, why in outcomes),
        passed == n,
    )


FAULTS = [
    Fault("the agent killed in mid-action", agent_killed, "nodes"),
    Fault("the sim killed in mid-episode", sim_killed, "nodes"),
    Fault("the controller killed in mid-action (torque guard)", controller_killed, "nodes"),
    Fault("clock: joint-state stamps 1 s back or ahead (lockstep)", clock_breaks, "clock"),
]
