"""The arithmetic floor of training: an update's matrix-product FLOPs against this core's peak rate.

Every decision of a training episode, from a seed's ``learning_starts``-th on, costs one agent update
(Algorithm 1, line 18: SAC, then Q_risk and pi_rec), and every offline pretraining step one safety update (Q_risk and pi_rec). At batch 256 on
256-256 networks these are nearly all matrix products, so no implementation on a core runs a study faster
than its products' FLOPs over the core's peak product rate: ``floor_s`` is that bound, which
``bresa bench train`` prints per decision and the README applies to the navigation study.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Callable

import torch
from torch.utils.flop_counter import FlopCounterMode


def counted_flops(fn: Callable[[], object]) -> int:
    """The FLOPs of the matrix products (mm, addmm, bmm, baddbmm, ...) that one call of ``fn`` runs,
    forward and backward, as torch's FlopCounterMode counts them (2 per multiply-add)."""
    with FlopCounterMode(display=False) as counter:
        fn()
    return int(counter.get_total_flops())


def matmul_peak_gflops(n: int = 1024, seconds: float = 1.0) -> float:
    """One thread's float32 product rate on n x n matrices (GFLOP/s), the best of short repeats: the
    core's peak for the products an update is made of (a 256 x 256 product runs at about the same rate,
    alone)."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # one core's rate, whatever this process runs with
    try:
        a, b = torch.randn(n, n), torch.randn(n, n)
        for _ in range(3):
            a @ b
        best, deadline = float("inf"), time.perf_counter() + seconds
        while time.perf_counter() < deadline:
            t0 = time.perf_counter()
            a @ b
            best = min(best, time.perf_counter() - t0)
    finally:
        torch.set_num_threads(threads)
    return 2.0 * n**3 / best / 1e9


def floor_s(
    updates: int, pretrain_steps: int, update_flop: float, safety_update_flop: float, peak_gflops: float, cores: int = 1
) -> float:
    """Seconds that ``updates`` agent updates and ``pretrain_steps`` safety updates take at least on
    ``cores`` cores running products at ``peak_gflops`` each, and nothing else."""
    if peak_gflops <= 0 or cores < 1:
        raise ValueError(f"peak_gflops must be > 0 and cores >= 1, got {peak_gflops} and {cores}")
    return (updates * update_flop + pretrain_steps * safety_update_flop) / (peak_gflops * 1e9 * cores)


def update_flops(run) -> tuple[int, int]:
    """(agent update, safety update) product FLOPs for ``run``'s networks and batch (a ``RunConfig``): counted
    on an agent built for its env, whose buffers hold ``learning_starts`` random transitions (the count does
    not depend on their values)."""
    import numpy as np

    from bresa_agent.learning.replay_buffer import Transition
    from bresa_agent.training.seed_run import build_agent
    from bresa_agent.training.tasks import make_env

    # counted under autograd: torch's counter does not see the products of the explicit updates' compiled
    # calls (the same updates, a product fewer each: the actors' backward through the twins' min or max)
    autograd = dataclasses.replace(run.agent, sac_update="autograd", safety_update="autograd")
    run = dataclasses.replace(run, agent=autograd)
    with torch.random.fork_rng(devices=[]):  # the caller's torch RNG stays as it was
        env = make_env(run)
        env.observation_space.seed(0)
        env.action_space.seed(0)
        agent = build_agent(run, env, np.random.default_rng(0))
        for k in range(max(run.agent.learning_starts, run.agent.batch_size, 1)):
            obs, nxt = env.observation_space.sample(), env.observation_space.sample()
            agent.observe(Transition(obs, env.action_space.sample().astype(np.float64), 0.0, float(k == 0), nxt, 0.0))
        return counted_flops(agent.update), counted_flops(agent.update_safety)
