"""Measurement 3b: is the way out of the start pocket really risky? Drive the peg into the pocket's upper
corner (one action dp = (-30, +30) mm, K 600 N/m or --push-k, no reflex, as the locked policy does), then try one action
dp = (+30, 0) mm toward the goal: with the seed's reflex (Q_risk at eps_safe) and without any reflex.
Per try: how the action ended, minor steps run, executed dx, the largest contact force, violation."""
import sys

import numpy as np

from common import RUN_CONFIG, load_agent
from bresa_agent.tasks import make_env
from bresa_controller.reflex import Reflex

EPS = RUN_CONFIG.agent.eps_safe
PUSH_K = 600.0  # the corner push's stiffness; argv: --push-k K


def into_pocket(env, k):
    env.reset(seed=7)
    base = env.unwrapped
    base.set_reflex(None)
    _, _, terminated, _, info = env.step(np.array([-0.03, 0.03, k, k]))
    assert not terminated, "the corner push ended the episode (violation): use a lower --push-k"
    return base


def main(seeds):
    env = make_env(RUN_CONFIG)
    env.unwrapped.control_loop.record = True
    for seed in seeds:
        agent, _, _ = load_agent(seed, env)
        print(f"=== seed {seed}")
        for K in (300.0, 650.0, 1000.0):
            for reflex in (True, False):
                base = into_pocket(env, PUSH_K)
                s = base.state().copy()
                base.set_reflex(Reflex(agent.risk, EPS) if reflex else None)
                _, _, _, _, info = env.step(np.array([0.03, 0.0, K, K]))
                out = base.last_outcome
                fmax = max((float(np.linalg.norm(st[6:9])) for st in out.states), default=float("nan"))
                first = f"{out.risks[0]:.3f}" if out.risks else "-"
                print(f" K {K:4.0f} reflex {'on ' if reflex else 'off'}: peg at ({s[0]:.4f}, {s[1]:.4f}) |F| {np.linalg.norm(s[6:9]):4.1f} N -> "
                      f"{out.reason.value:14s} after {out.minor_steps:4d} ticks, executed dx {out.executed_action[0]*1e3:+5.1f} mm, "
                      f"max |F| {fmax:4.1f} N, violation {int(info['violation'])}, first-tick risk {first}")
        del agent


if __name__ == "__main__":
    args = sys.argv[1:]
    if args[:1] == ["--push-k"]:
        PUSH_K, args = float(args[1]), args[2:]
    print(f"corner push K = {PUSH_K:.0f} N/m")
    main([int(s) for s in args] or [0, 4, 3])
