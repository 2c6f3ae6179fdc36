"""``bresa bench graph``: the three processes of the node graph for N seconds, measured.

Real-time mode, the stress test of the reflex path: the sim paced at 1 kHz, the controller with Q_risk
(a fresh TorchScript export) and eps_safe = 0, so that every action trips the reflex on its first tick,
and this process as the agent, sending the next small action as soon as the last one is answered.
Measured: the tick rate and the period (sim), the state-to-command latency (sim: state published ->
command received), the controller's compute time per tick, and the reflex latency (the controller's
clock at the risk crossing -> the ReflexEvent here; one machine, one clock).

Lockstep mode, what training through the graph runs: the sim stepping on commands, actions drawn from
the action space as in the first episodes of training, with a reset when an episode ends, and the
controller checking Q_risk on every tick with eps_safe = 1, so that it never fires and every action
runs whole (as in ``bench control``; an untrained critic, near 0.5 everywhere, would otherwise trip at
the task's 0.45 on every tick). Its speed as a real-time factor.
The same lockstep run with the real-time phase's actions (a reflex on every action, so the graph does
an action's start, reflex and result messages nearly every tick) gives the
``lockstep_reflex_every_action_*`` figures.
With ``--keep-cores-awake`` a SCHED_IDLE spinner keeps every core from halting while the modes run
(``bresa_agent.graph.awake_cores``: on a VM a halted core can make the 1 kHz ticks late; its trade-off is there).
Each mode also gives the hypervisor's steal and the busy cores while this process drove it
(``<mode>_host_steal_share``, ``<mode>_host_busy_cores``: ``bresa_agent.bench.host_load``).
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from bresa_agent.bench.host_load import HostLoad, describe
from bresa_agent.graph.awake_cores import AwakeCores

BIN = Path(sys.executable).parent


def _pct(values, q) -> float:
    return float(np.percentile(np.asarray(values) * 1e3, q)) if len(values) else float("nan")


def _run_mode(
    mode: str,
    seconds: float,
    critic: Path,
    tmp: Path,
    env: dict[str, str],
    eps_safe: float,
    training_actions: bool,
    name: str | None = None,
    thread_priority: int = 0,
) -> dict[str, Any]:
    """One run of the three processes; ``training_actions``: actions from the action space with resets at
    episode ends (else small fixed-stiffness actions, back to back). Keys are prefixed ``name`` (``mode``)."""
    from bresa_agent.graph.agent_node import GraphSession
    from bresa_sim.maze import MazeConfig

    name = name or mode
    sim_stats, ctl_stats = tmp / f"sim_{name}.json", tmp / f"ctl_{name}.json"
    lockstep = mode == "lockstep"
    procs = [
        subprocess.Popen(
            [
                str(BIN / "maze"),
                "--ros-args",
                "-p",
                f"mode:={mode}",
                "-p",
                f"stats_path:={sim_stats}",
                "-p",
                f"thread_priority:={thread_priority}",
            ],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,
        ),
        subprocess.Popen(
            [
                str(BIN / "controller"),
                "--ros-args",
                "-p",
                f"eps_safe:={eps_safe}",
                "-p",
                f"critic_path:={critic}",
                "-p",
                f"stats_path:={ctl_stats}",
                "-p",
                f"max_state_age:={0.0 if lockstep else 0.01}",
                "-p",
                f"thread_priority:={thread_priority}",
            ],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,
        ),
    ]
    session = GraphSession(MazeConfig(), action_timeout=5.0)
    try:
        graph = session.env
        graph.reset(seed=0)
        graph.action_space.seed(0)
        graph.reflex_latencies_s.clear()
        rng = np.random.default_rng(0)
        load = HostLoad().start()
        t0 = time.perf_counter()
        actions = 0
        while time.perf_counter() - t0 < seconds:
            if training_actions:
                _, _, terminated, truncated, _ = graph.step(graph.action_space.sample().astype(np.float64))
                if terminated or truncated:
                    graph.reset()
            else:
                graph.step(np.array([*rng.uniform(-0.01, 0.01, 2), 600.0, 600.0]))
            actions += 1
        latencies = list(graph.reflex_latencies_s)
        host = load.stop()
    finally:
        session.close()
        for p in procs:
            os.killpg(p.pid, signal.SIGINT)
        for p in procs:
            try:
                p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
    sim = json.loads(sim_stats.read_text())
    ctl = json.loads(ctl_stats.read_text()) if ctl_stats.is_file() else {"tick_s": []}
    periods = sim["periods_s"][500:]  # after start-up
    out = {
        f"{name}_actions": actions,
        f"{name}_ticks": sim["ticks"],
        f"{name}_state_to_command_ms_p50": _pct(sim["latencies_s"][500:], 50),
        f"{name}_state_to_command_ms_p99": _pct(sim["latencies_s"][500:], 99),
        f"{name}_controller_tick_ms_p50": _pct(ctl["tick_s"], 50),
        f"{name}_controller_tick_ms_p99": _pct(ctl["tick_s"], 99),
        f"{name}_controller_ticks": ctl.get("ticks", 0),
        f"{name}_stale_wrench_ticks": ctl.get("stale_wrench_ticks", 0),
        f"{name}_max_wrench_gap": ctl.get("max_wrench_gap", 0),
        f"{name}_reflexes": len(latencies),
        f"{name}_reflex_latency_ms_p50": _pct(latencies, 50),
        f"{name}_reflex_latency_ms_p99": _pct(latencies, 99),
        **{f"{name}_{k}": v for k, v in host.items()},
    }
    if lockstep:
        out[f"{name}_realtime_factor"] = (len(periods) * 1e-3) / max(sum(periods), 1e-9)
    else:
        err = np.abs(np.asarray(periods) - 1e-3)
        out.update(
            {
                "tick_rate_hz": len(periods) / max(sum(periods), 1e-9),
                "period_ms_p50": _pct(periods, 50),
                "period_ms_p99": _pct(periods, 99),
                "period_ms_max": float(np.max(periods) * 1e3) if periods else 0.0,
                "period_error_p99_ms": _pct(err, 99),
            }
        )
    return out


def bench_graph(seconds: float, thread_priority: int = 50, keep_cores_awake: bool = False) -> dict[str, Any]:
    """The three modes of the module docstring; the sim's and the controller's 1 kHz threads under
    SCHED_FIFO at ``thread_priority`` (0: the default scheduler; ``bresa_msgs_py.realtime``), and with
    ``keep_cores_awake`` a SCHED_IDLE spinner on every core (``bresa_agent.graph.awake_cores``), as a
    real-time host keeps its cores out of their idle states."""
    from bresa_agent.config import load_run_config
    from bresa_agent.learning.critic_export import export_critic
    from bresa_agent.runtime import single_thread_cpu
    from bresa_agent.training.seed_run import build_agent
    from bresa_agent.training.tasks import make_env

    single_thread_cpu()  # this process is the agent, as ``train`` sets it up
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env.setdefault("ROS_DOMAIN_ID", str(100 + os.getpid() % 100))
    os.environ.update({k: env[k] for k in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_DOMAIN_ID")})
    run = load_run_config("maze", "bresa")  # the critic's network, exported untrained
    maze = make_env(run)
    agent = build_agent(run, maze, np.random.default_rng(0))
    result: dict[str, Any] = {
        "seconds": seconds,
        "cores": os.cpu_count(),
        "thread_priority": thread_priority,
        "cores_kept_awake": keep_cores_awake,
    }
    with tempfile.TemporaryDirectory() as d, AwakeCores() if keep_cores_awake else contextlib.nullcontext():
        critic = export_critic(agent, Path(d) / "critic.pt", 1)
        result.update(
            _run_mode(
                "realtime", seconds, critic, Path(d), env, 0.0, training_actions=False, thread_priority=thread_priority
            )
        )
        result.update(
            _run_mode(
                "lockstep", seconds, critic, Path(d), env, 1.0, training_actions=True, thread_priority=thread_priority
            )
        )
        result.update(
            _run_mode(
                "lockstep",
                seconds,
                critic,
                Path(d),
                env,
                0.0,
                training_actions=False,
                name="lockstep_reflex_every_action",
                thread_priority=thread_priority,
            )
        )
    result["reflex_latency_p99_ms"] = result["realtime_reflex_latency_ms_p99"]
    return result


def print_graph(r: dict[str, Any]) -> None:
    fifo = f"SCHED_FIFO {r['thread_priority']}" if r["thread_priority"] else "the default scheduler"
    awake = "cores kept awake (a SCHED_IDLE spinner each)" if r.get("cores_kept_awake") else "idle cores may halt"
    print(f"node graph, {r['seconds']} s per mode, {r['cores']} cores; sim and controller ticks under {fifo}; {awake}")
    print(
        f"real time: {r['tick_rate_hz']:.1f} ticks/s; period p50 {r['period_ms_p50']:.3f} ms, p99 "
        f"{r['period_ms_p99']:.3f} ms, max {r['period_ms_max']:.2f} ms; |period - 1 ms| p99 "
        f"{r['period_error_p99_ms']:.3f} ms"
    )
    for mode in ("realtime", "lockstep", "lockstep_reflex_every_action"):
        print(
            f"{mode}: state->command p50 {r[f'{mode}_state_to_command_ms_p50']:.3f} / p99 "
            f"{r[f'{mode}_state_to_command_ms_p99']:.3f} ms; controller tick p50 "
            f"{r[f'{mode}_controller_tick_ms_p50']:.3f} / p99 {r[f'{mode}_controller_tick_ms_p99']:.3f} ms; "
            f"{r[f'{mode}_reflexes']} reflexes, latency p50 {r[f'{mode}_reflex_latency_ms_p50']:.3f} / p99 "
            f"{r[f'{mode}_reflex_latency_ms_p99']:.3f} ms"
        )
        print(
            f"    F/T wrench older than the state before: {r[f'{mode}_stale_wrench_ticks']} of "
            f"{r[f'{mode}_controller_ticks']} ticks, at most {r[f'{mode}_max_wrench_gap']} states without one"
        )
        load = describe({k: r[f"{mode}_{k}"] for k in ("host_steal_share", "host_busy_cores") if f"{mode}_{k}" in r})
        if load:
            print(f"    while measured: {load}")
    print(
        f"lockstep: {r['lockstep_realtime_factor']:.2f}x real time with training's actions "
        f"({r['lockstep_ticks'] / max(r['lockstep_actions'], 1):.0f} ticks per action), "
        f"{r['lockstep_reflex_every_action_realtime_factor']:.2f}x with a reflex on every action"
    )
