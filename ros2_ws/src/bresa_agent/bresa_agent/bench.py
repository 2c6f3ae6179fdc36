"""``bresa bench train --task nav``: SAC updates/s and env decisions/s of our agent beside
Stable-Baselines3's SAC on the same env and network sizes, one thread each, in one run.

Prints a table, or one JSON object with ``--json`` (``updates_per_s``, ``sb3_updates_per_s``,
``ratio_vs_sb3``, ...). A benchmark prints figures; it asserts nothing.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from typing import Any, Sequence

import numpy as np
import torch

from bresa_agent.config import ConfigError, load_run_config
from bresa_agent.loops import run_episode
from bresa_agent.replay_buffer import Transition
from bresa_agent.runtime import single_thread_cpu
from bresa_agent.tasks import make_env
from bresa_agent.trainer import build_agent


def _rate(fn, n: int, warmup: int) -> float:
    for _ in range(warmup):
        fn()
    start = time.perf_counter()
    for _ in range(n):
        fn()
    return n / (time.perf_counter() - start)


def bench_ours(run, updates: int, fill: int, seed: int = 0) -> dict[str, float]:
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
    sac = agent.task_policy
    updates_per_s = _rate(lambda: sac.update(agent.task_buffer.sample(c.batch_size, rng)), updates, 20)
    full_per_s = _rate(agent.update, max(updates // 2, 10), 5)
    decisions = {}
    for name, reflex in (("bresa", True), ("baseline", False)):
        n, start = 0, time.perf_counter()
        while time.perf_counter() - start < 2.0:
            n += run_episode(env, agent, reflex, c.eps_safe, 0, learn=False).decisions
        decisions[name] = n / (time.perf_counter() - start)
    return {"updates_per_s": updates_per_s, "agent_updates_per_s": full_per_s,
            "decisions_per_s": decisions["bresa"], "baseline_decisions_per_s": decisions["baseline"]}


def bench_sb3(run, updates: int, fill: int, seed: int = 0) -> dict[str, float]:
    from stable_baselines3 import SAC

    env = make_env(run)
    c = run.agent
    model = SAC("MlpPolicy", env, learning_rate=c.lr, buffer_size=max(fill, c.batch_size) + 10,
                learning_starts=fill, batch_size=c.batch_size, tau=c.tau, gamma=c.gamma_task,
                policy_kwargs={"net_arch": list(c.hidden)}, device="cpu", seed=seed, verbose=0)
    start = time.perf_counter()
    model.learn(total_timesteps=fill)  # collection only: no update before learning_starts
    decisions_per_s = fill / (time.perf_counter() - start)
    model.train(gradient_steps=20, batch_size=c.batch_size)
    start = time.perf_counter()
    model.train(gradient_steps=updates, batch_size=c.batch_size)
    return {"sb3_updates_per_s": updates / (time.perf_counter() - start), "sb3_decisions_per_s": decisions_per_s}


def bench_train(task: str, updates: int, fill: int, overrides: Sequence[str]) -> dict[str, Any]:
    run = load_run_config(task, "bresa", overrides=overrides)
    single_thread_cpu()
    result: dict[str, Any] = {"task": task, "threads": torch.get_num_threads(), "batch_size": run.agent.batch_size,
                              "hidden": list(run.agent.hidden), "updates": updates}
    result.update(bench_ours(run, updates, fill))
    result.update(bench_sb3(run, updates, fill))
    result["ratio_vs_sb3"] = result["updates_per_s"] / result["sb3_updates_per_s"]
    return result


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="bresa bench", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="what", required=True)
    t = sub.add_parser("train", help="SAC updates/s and env decisions/s, ours beside SB3")
    t.add_argument("--task", default="nav")
    t.add_argument("--updates", type=int, default=300, help="timed SAC updates per implementation")
    t.add_argument("--fill", type=int, default=2000, help="random decisions collected before timing updates")
    t.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    t.add_argument("--json", action="store_true", help="print one JSON object")
    args = p.parse_args(argv)
    try:
        result = bench_train(args.task, args.updates, args.fill, args.overrides)
    except ConfigError as exc:
        print(f"bresa bench: error: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(result))
        return 0
    print(f"task {result['task']}, {result['threads']} thread, batch {result['batch_size']}, hidden {result['hidden']}")
    print(f"{'':28}{'ours':>10}{'SB3':>10}")
    print(f"{'SAC updates/s':28}{result['updates_per_s']:>10.1f}{result['sb3_updates_per_s']:>10.1f}")
    print(f"{'env decisions/s (no update)':28}{result['decisions_per_s']:>10.1f}{result['sb3_decisions_per_s']:>10.1f}")
    print(f"{'baseline decisions/s':28}{result['baseline_decisions_per_s']:>10.1f}")
    print(f"{'agent updates/s (SAC+Q_risk+DDPG)':28}{result['agent_updates_per_s']:>6.1f}")
    print(f"ratio vs SB3 (SAC updates/s): {result['ratio_vs_sb3']:.2f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
