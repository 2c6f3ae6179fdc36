"""Benchmarks that print figures (they assert nothing), one thread each.

- ``bresa bench train --task nav``: SAC updates/s and env decisions/s of our agent beside
  Stable-Baselines3's SAC on the same env and network sizes (``ratio_vs_sb3``), and an update's FLOPs
  against this core's peak product rate (``bresa_agent.bench.flops``: the floor of a decision's time).
- ``bresa bench graph``: the sim, controller and an agent over DDS (``bench.node_graph``).
- ``bresa bench control --task maze``: control ticks/s in one process (MuJoCo step + Pinocchio
  impedance + Q_risk on every tick) as a real-time factor, the whole tick and the ``mj_step`` inside it
  (``tick_over_step``: their p50s' ratio, which holds across machines where absolute speeds do not),
  the sum of the tick's compiled calls over that step (``native_over_step``: the ratio's floor without
  Python between them; ``bench.tick_timer``), the impedance law and the critic alone per tick (p50/p99
  us), and the wall time of one training episode.

``--json`` prints one JSON object instead of the table. Each also gives the hypervisor's steal and the
busy cores during its timed window (``host_steal_share``, ``host_busy_cores``: ``bresa_agent.bench.host_load``),
as a VM's figures move with them.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from typing import Any, Sequence

import numpy as np
import torch

from bresa_agent.bench.flops import floor_s, matmul_peak_gflops, update_flops
from bresa_agent.bench.host_load import HostLoad, describe
from bresa_agent.bench.tick_timer import NativeTimer, TickTimer, percentiles_us
from bresa_agent.cli import add_set_argument
from bresa_agent.config import TASK_ENV_CONFIGS, ConfigError, load_run_config
from bresa_agent.extras import require
from bresa_agent.learning.replay_buffer import Transition
from bresa_agent.runtime import single_thread_cpu
from bresa_agent.training.decision_loop import run_episode
from bresa_agent.training.seed_run import build_agent
from bresa_agent.training.tasks import make_env


def _rate(fn, n: int, warmup: int) -> float:
    for _ in range(warmup):
        fn()
    start = time.perf_counter()
    for _ in range(n):
        fn()
    return n / (time.perf_counter() - start)


def ours(run, fill: int, seed: int = 0):
    """(the agent, one SAC update of it, decisions/s of both methods), on a buffer of ``fill`` random
    decisions."""
    torch.manual_seed(seed)
    env = make_env(run)
    env.reset(seed=seed)
    env.action_space.seed(seed)
    rng = np.random.default_rng(seed)
    agent = build_agent(run, env, rng)
    obs, _ = env.reset()
    for _ in range(fill):  # random decisions fill the task buffer
        a = env.action_space.sample().astype(np.float64)
        nxt, r, term, trunc, info = env.step(a)
        agent.observe(Transition(obs, info["executed_action"], r, info["cost"], nxt, float(info["success"])))
        obs = nxt if not (term or trunc) else env.reset()[0]
    c = run.agent
    decisions = {}
    for name, reflex in (("bresa", True), ("baseline", False)):
        n, start = 0, time.perf_counter()
        while time.perf_counter() - start < 2.0:
            n += run_episode(env, agent, reflex, c.eps_safe, 0, learn=False).decisions
        decisions[name] = n / (time.perf_counter() - start)
    return agent, (lambda: agent.task_policy.update(agent.task_buffer.sample(c.batch_size, rng))), decisions


def sb3(run, fill: int, seed: int = 0):
    """(one SB3 SAC update, its decisions/s while collecting ``fill`` random decisions) on the same env
    and network sizes."""
    from stable_baselines3 import SAC

    env = make_env(run)
    c = run.agent
    model = SAC(
        "MlpPolicy",
        env,
        learning_rate=c.lr,
        buffer_size=max(fill, c.batch_size) + 10,
        learning_starts=fill,
        batch_size=c.batch_size,
        tau=c.tau,
        gamma=c.gamma_task,
        policy_kwargs={"net_arch": list(c.hidden)},
        device="cpu",
        seed=seed,
        verbose=0,
    )
    start = time.perf_counter()
    model.learn(total_timesteps=fill)  # collection only: no update before learning_starts
    decisions_per_s = fill / (time.perf_counter() - start)
    return (lambda: model.train(gradient_steps=1, batch_size=c.batch_size)), decisions_per_s


def bench_train(task: str, updates: int, fill: int, overrides: Sequence[str]) -> dict[str, Any]:
    """SAC updates/s of ours and SB3's, timed one update each in alternation: a VM's speed can drift
    within seconds (blocks of updates, alternating, give ratios that move widely within one run), so each
    of ours runs beside one of SB3's. Rates from the median update time (robust to a preempted update);
    the ratio is SB3's median time over ours."""
    run = load_run_config(task, "bresa", overrides=overrides)
    single_thread_cpu()
    result: dict[str, Any] = {
        "task": task,
        "threads": torch.get_num_threads(),
        "batch_size": run.agent.batch_size,
        "hidden": list(run.agent.hidden),
        "sac_update": run.agent.sac_update,
        "safety_update": run.agent.safety_update,
        "updates": updates,
    }
    agent, our_update, decisions = ours(run, fill)
    sb3_update, sb3_decisions_per_s = sb3(run, fill)
    for fn in (our_update, sb3_update):
        _rate(fn, 0, 20)  # warm-up
    times = np.empty((updates, 2))
    load = HostLoad().start()
    for i in range(updates):
        for j, fn in enumerate((our_update, sb3_update)):
            t0 = time.perf_counter()
            fn()
            times[i, j] = time.perf_counter() - t0
    result.update(load.stop())
    our_s, sb3_s = np.median(times, axis=0)
    result.update(
        {
            "updates_per_s": 1.0 / our_s,
            "sb3_updates_per_s": 1.0 / sb3_s,
            "ratio_vs_sb3": sb3_s / our_s,
            "ratio_vs_sb3_mean_time": float(times[:, 1].mean() / times[:, 0].mean()),
            "agent_updates_per_s": _rate(agent.update, max(updates // 4, 10), 5),
            "decisions_per_s": decisions["bresa"],
            "baseline_decisions_per_s": decisions["baseline"],
            "sb3_decisions_per_s": sb3_decisions_per_s,
        }
    )
    result.update(_floor(run, result["agent_updates_per_s"]))
    return result


def _floor(run, agent_updates_per_s: float) -> dict[str, Any]:
    """An agent update's and a safety update's product FLOPs, the core's peak rate for them, and what
    they make the least time of an update and the share of the peak that ours reaches."""
    update_flop, safety_flop = update_flops(run)
    peak = matmul_peak_gflops()
    floor_ms = 1e3 * floor_s(1, 0, update_flop, safety_flop, peak)
    return {
        "agent_update_gflop": update_flop / 1e9,
        "safety_update_gflop": safety_flop / 1e9,
        "matmul_peak_gflops": peak,
        "agent_update_floor_ms": floor_ms,
        "agent_update_peak_share": floor_ms * agent_updates_per_s / 1e3,
    }


def _random_actions(env, seconds: float, timer: TickTimer | NativeTimer) -> tuple[int, float]:
    """Random actions for ``seconds`` (a new episode where one ends), ``timer`` told of each new action;
    (the ticks run, the seconds they took)."""
    ticks, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        timer.new_action()
        _, _, term, trunc, info = env.step(env.action_space.sample().astype(np.float64))
        ticks += info["minor_steps"]
        if term or trunc:
            env.reset()
    return ticks, time.perf_counter() - start


def _native_phase(env, seconds: float) -> dict[str, Any]:
    """``NativeTimer``'s figures over ``seconds`` more of random actions (after the timed ticks)."""
    native = NativeTimer(env)
    with native.patched():
        _random_actions(env, seconds, native)
    return native.result()


def bench_control(task: str, seconds: float, episode_horizon: int | None, overrides: Sequence[str]) -> dict[str, Any]:
    """Control-loop speed of ``task`` with the critic checked on every tick (Bresa's reflex)."""
    from bresa_core.reflex import Reflex

    if task != "maze":
        raise ConfigError(f"bench control measures the 1 kHz maze controller; got task {task!r}")
    run = load_run_config(task, "bresa", overrides=overrides)
    single_thread_cpu()
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    env = make_env(run)
    env.reset(seed=0)
    env.action_space.seed(0)
    agent = build_agent(run, env, rng)
    never = Reflex(agent.risk, 1.0)  # evaluates Q_risk on every tick, never fires: the loop runs whole
    env.set_reflex(never)
    load = HostLoad().start()
    timer = TickTimer(env)
    ticks, elapsed = _random_actions(env, seconds, timer)
    tick_times = timer.stop()
    host = load.stop()
    tick_times.update(_native_phase(env, seconds / 2))
    dt = env.physics.model.opt.timestep
    # the parts alone, on the states of a fresh action
    env.reset(seed=1)
    imp, crit, step = [], [], []
    action = np.array([0.02, 0.01, 600.0, 400.0])
    ctrl = env.controller
    for minor in env.intermediate_action(action):
        tau_prev = ctrl.tau.copy()
        t0 = time.perf_counter()
        env.impedance.forward(env.physics.q, env.physics.dq)
        env.impedance.torque(ctrl._target, tau_prev, ctrl._trajectory.reference(ctrl.ticks + 1))
        t1 = time.perf_counter()
        agent.risk(env.state(), minor)
        t2 = time.perf_counter()
        env.execute_action(minor)
        t3 = time.perf_counter()
        imp.append(t1 - t0)
        crit.append(t2 - t1)
        step.append(t3 - t2)
        if len(imp) >= 2000:
            break
    imp50, imp99 = percentiles_us(imp)
    crit50, crit99 = percentiles_us(crit)
    step50, step99 = percentiles_us(step)
    # one training episode (updates on random transitions already stored)
    env.reset(seed=2)
    obs, _ = env.reset()
    for _ in range(run.agent.learning_starts):
        a = env.action_space.sample().astype(np.float64)
        nxt = obs + rng.normal(0, 0.01, obs.shape)
        agent.observe(Transition(obs, a, 0.0, 0.0, nxt.astype(np.float32), 0.0))
    if episode_horizon is not None:
        env.horizon = episode_horizon
    t0 = time.perf_counter()
    stats = run_episode(env, agent, True, run.agent.eps_safe, 1, learn=True)
    episode_s = time.perf_counter() - t0
    ticks_per_s = ticks / elapsed
    return {
        "task": task,
        "threads": torch.get_num_threads(),
        "seconds": round(elapsed, 2),
        "ticks": ticks,
        "ticks_per_s": ticks_per_s,
        "realtime_factor": ticks_per_s * dt,
        **tick_times,
        "impedance_us_p50": imp50,
        "impedance_us_p99": imp99,
        "critic_us_p50": crit50,
        "critic_us_p99": crit99,
        "execute_action_us_p50": step50,
        "execute_action_us_p99": step99,
        "episode_decisions": stats.decisions,
        "episode_wall_s": episode_s,
        "episode_s_per_decision": episode_s / max(stats.decisions, 1),
        **host,
    }


def _print_control(r: dict[str, Any]) -> None:
    print(f"task {r['task']}, {r['threads']} thread, {r['ticks']} ticks in {r['seconds']} s with Q_risk on every tick")
    print(f"control ticks/s           {r['ticks_per_s']:10.0f}  ({r['realtime_factor']:.2f}x real time at 1 kHz)")
    if describe(r):
        print(f"while timed: {describe(r)}")
    print(f"{'per tick (us)':26}{'p50':>10}{'p99':>10}")
    print(f"{'whole tick':26}{r['tick_us_p50']:>10.1f}{r['tick_us_p99']:>10.1f}")
    print(f"{'mj_step in the tick':26}{r['mj_step_us_p50']:>10.1f}{r['mj_step_us_p99']:>10.1f}")
    print(
        f"tick_over_step            {r['tick_over_step']:10.2f}  (the tick's p50 over its mj_step's; "
        f"{r['timed_ticks']} ticks timed)"
    )
    print(
        f"native_over_step          {r['native_over_step']:10.2f}  (the compiled calls' sum per tick over its "
        f"mj_step's: the ratio without Python between them; {r['native_timed_ticks']} ticks)"
    )
    print(f"{'impedance law':26}{r['impedance_us_p50']:>10.1f}{r['impedance_us_p99']:>10.1f}")
    print(f"{'critic Q_risk':26}{r['critic_us_p50']:>10.1f}{r['critic_us_p99']:>10.1f}")
    print(f"{'execute_action (all)':26}{r['execute_action_us_p50']:>10.1f}{r['execute_action_us_p99']:>10.1f}")
    print(
        f"training episode: {r['episode_decisions']} decisions in {r['episode_wall_s']:.1f} s "
        f"({1e3 * r['episode_s_per_decision']:.1f} ms per decision)"
    )


def parser() -> argparse.ArgumentParser:
    """``bresa bench``'s arguments."""
    p = argparse.ArgumentParser(prog="bresa bench", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="what", required=True)
    t = sub.add_parser("train", help="SAC updates/s and env decisions/s, ours beside SB3")
    t.add_argument("--task", default="nav", choices=tuple(TASK_ENV_CONFIGS))
    t.add_argument("--updates", type=int, default=400, help="timed SAC updates per implementation, alternating")
    t.add_argument("--fill", type=int, default=2000, help="random decisions collected before timing updates")
    add_set_argument(t, None)
    t.add_argument("--json", action="store_true", help="print one JSON object")
    c = sub.add_parser("control", help="1 kHz control ticks/s with the critic on every tick, and its parts")
    c.add_argument("--task", default="maze", choices=("maze",), help="the 1 kHz maze controller's loop")
    c.add_argument("--seconds", type=float, default=10.0, help="timed control loop")
    c.add_argument("--episode-horizon", type=int, default=None, help="decisions of the timed episode (default: H)")
    add_set_argument(c, None)
    c.add_argument("--json", action="store_true", help="print one JSON object")
    g = sub.add_parser("graph", help="the three processes over DDS: tick rate, latencies, lockstep speed")
    g.add_argument("--seconds", type=float, default=10.0, help="measured seconds per mode")
    g.add_argument(
        "--thread-priority",
        type=int,
        default=50,
        metavar="N",
        help="SCHED_FIFO priority of the sim's and the controller's 1 kHz threads, as ros2_control's "
        "controller manager sets its own (default 50); 0: the default scheduler",
    )
    g.add_argument(
        "--keep-cores-awake",
        action="store_true",
        help="a SCHED_IDLE spinner on every core while measuring, so that no core halts when idle, "
        "as a real-time host keeps its cores (bresa_agent.graph.awake_cores: its trade-off)",
    )
    g.add_argument("--json", action="store_true", help="print one JSON object")
    e = sub.add_parser("executor", help="the nodes' 1 kHz wait (hot_loop) against rclpy's EventsExecutor, over DDS")
    e.add_argument("--seconds", type=float, default=5.0, help="measured seconds per round and mode")
    e.add_argument("--rounds", type=int, default=3, help="rounds per mode, alternating")
    e.add_argument("--json", action="store_true", help="print one JSON object")
    return p


def check_counts(args: argparse.Namespace) -> None:
    """The flags that count or time something are positive (a finite number of seconds)."""
    for flag in ("updates", "fill", "episode_horizon", "rounds"):
        if getattr(args, flag, None) is not None and getattr(args, flag) < 1:
            raise ConfigError(f"--{flag.replace('_', '-')} must be >= 1, got {getattr(args, flag)}")
    if getattr(args, "seconds", None) is not None and not 0 < args.seconds < float("inf"):
        raise ConfigError(f"--seconds must be a positive number, got {args.seconds}")


def main(argv: Sequence[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        check_counts(args)
        if args.what == "train":  # (before our side's timing: SB3's SAC is timed beside it)
            require("stable_baselines3", "bresa bench train", "stable-baselines3")
    except ConfigError as exc:
        print(f"bresa bench: error: {exc}", file=sys.stderr)
        return 2
    if args.what == "executor":
        from bresa_agent.bench.executor import bench_executor, print_executor

        result = bench_executor(args.seconds, args.rounds)
        print(json.dumps(result)) if args.json else print_executor(result)
        return 0
    if args.what == "graph":
        from bresa_agent.bench.node_graph import bench_graph, print_graph
        from bresa_msgs_py.realtime import check_priority

        try:
            priority = check_priority(args.thread_priority)
        except ValueError as exc:
            print(f"bresa bench: error: {exc}", file=sys.stderr)
            return 2
        from bresa_agent.graph.awake_cores import available

        if args.keep_cores_awake and (why := available()) is not None:
            print(f"bresa bench: error: {why}", file=sys.stderr)
            return 2
        result = bench_graph(args.seconds, priority, args.keep_cores_awake)
        print(json.dumps(result)) if args.json else print_graph(result)
        return 0
    try:
        if args.what == "control":
            result = bench_control(args.task, args.seconds, args.episode_horizon, args.overrides)
        else:
            result = bench_train(args.task, args.updates, args.fill, args.overrides)
    except ConfigError as exc:
        print(f"bresa bench: error: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(result))
        return 0
    if args.what == "control":
        _print_control(result)
        return 0
    print(
        f"task {result['task']}, {result['threads']} thread, batch {result['batch_size']}, hidden {result['hidden']}, "
        f"our SAC update: {result['sac_update']}, safety update: {result['safety_update']}"
    )
    print(f"{'':28}{'ours':>10}{'SB3':>10}")
    print(f"{'SAC updates/s':28}{result['updates_per_s']:>10.1f}{result['sb3_updates_per_s']:>10.1f}")
    print(f"{'env decisions/s (no update)':28}{result['decisions_per_s']:>10.1f}{result['sb3_decisions_per_s']:>10.1f}")
    print(f"{'baseline decisions/s':28}{result['baseline_decisions_per_s']:>10.1f}")
    print(f"{'agent updates/s (SAC+Q_risk+DDPG)':28}{result['agent_updates_per_s']:>6.1f}")
    print(
        f"agent update: {result['agent_update_gflop']:.3f} GFLOP of products "
        f"({result['safety_update_gflop']:.3f} of them Q_risk+DDPG, a pretraining step); at this core's peak "
        f"{result['matmul_peak_gflops']:.0f} GFLOP/s at least {result['agent_update_floor_ms']:.2f} ms, "
        f"ours at {100 * result['agent_update_peak_share']:.0f}% of that peak"
    )
    print(
        f"ratio vs SB3 (SAC updates/s): {result['ratio_vs_sb3']:.2f}x from the median update times, "
        f"{result['ratio_vs_sb3_mean_time']:.2f}x from the mean ({result['updates']} updates each, alternating)"
    )
    if describe(result):
        print(f"while timed: {describe(result)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
