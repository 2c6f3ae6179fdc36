"""Measurement 2c: the same pocket state for every seed (m9's corner push, K 600 N/m: peg at the upper
corner, |F| 17 N): pi_task's mean action, the share of 1000 samples with dx > 0, pi_rec's action, and
SAC's Q toward +x against the policy's own action."""
import math
import sys

import numpy as np
import torch

from common import RUN_CONFIG, load_agent
from bresa_agent.tasks import make_env
from m9_pocket_exit import into_pocket


def main(seeds):
    env = make_env(RUN_CONFIG)
    for seed in seeds:
        agent, _, _ = load_agent(seed, env)
        s = into_pocket(env, 600.0).state().astype(np.float32).astype(np.float64)
        det = agent.task_action(s, deterministic=True)
        torch.manual_seed(seed)
        smp = np.array([agent.task_action(s) for _ in range(1000)])
        rec = agent.recovery_action(s, explore=False)
        o = torch.as_tensor(agent.norm.obs(s), dtype=torch.float32).unsqueeze(0)
        def q(a):
            with torch.no_grad():
                return agent.task_policy.critic(o, torch.as_tensor(agent.norm.action(a), dtype=torch.float32).unsqueeze(0)).min(0).values.item()
        print(f"seed {seed}: state ({s[0]:.4f}, {s[1]:.4f}) |F| {np.linalg.norm(s[6:9]):.1f} N | pi_task mean dp ({det[0]*1e3:+.1f}, {det[1]*1e3:+.1f}) mm "
              f"({math.degrees(math.atan2(det[1], det[0])):+.0f} deg) K ({det[2]:.0f}, {det[3]:.0f}); samples dx > 0: {np.mean(smp[:,0] > 0):.3f} | "
              f"pi_rec ({rec[0]*1e3:+.1f}, {rec[1]*1e3:+.1f}) mm K ({rec[2]:.0f}, {rec[3]:.0f}) | SAC Q: own mean action {q(det):+.1f}, "
              f"(+30, 0) mm at its K {q(np.array([0.03, 0.0, det[2], det[3]])):+.1f}")
        del agent


if __name__ == "__main__":
    main([int(s) for s in sys.argv[1:]] or [0, 1, 2, 3, 4])
