"""Measurement 1c: the stall before the lock. For episodes 10-30 of a seed (rebuilt from the task buffer):
where the peg spends the episode's decisions (median x, y of decisions past arc 55 cm, the last turn), the
executed direction there, and the executed dp of each episode's first decision from the start."""
import math
import sys

import numpy as np

from common import RUN_CONFIG, load_agent
from bresa_agent.tasks import make_env


def main(seeds):
    env = make_env(RUN_CONFIG)
    layout = env.layout
    for seed in seeds:
        agent, _, ck = load_agent(seed, env)
        tb = agent.task_buffer
        n = len(tb)
        obs = tb.obs[:n] * agent.norm.obs_scale + agent.norm.obs_center
        act = tb.action[:n] * agent.norm.act_scale + agent.norm.act_center
        lens = [int(r["decisions"]) for r in ck["rows"]]
        starts = np.r_[0, np.cumsum(lens)[:-1]]
        print(f"\n=== seed {seed}")
        for e in range(10, 31):
            i, L = starts[e - 1], lens[e - 1]
            s = slice(i, i + L)
            arcs = np.array([layout.project(p[:2])[0] for p in obs[s]])
            late = arcs > 0.55
            a0 = act[i]
            txt = f" ep {e:2d} ({L:3d} dec): first dp ({a0[0]*1e3:+5.1f}, {a0[1]*1e3:+5.1f}) mm K1 {a0[2]:4.0f}"
            if late.sum() >= 10:
                p = obs[s][late]
                da = act[s][late]
                dirs = np.degrees(np.arctan2(da[:, 1], da[:, 0]))
                big = np.hypot(da[:, 0], da[:, 1]) > 0.002
                txt += (f" | {late.sum():3d} decisions past arc 55 cm at x {np.median(p[:,0]):.4f}, y {np.median(p[:,1]):.4f}, "
                        f"|F| {np.median(np.linalg.norm(p[:,6:9],axis=1)):4.1f} N, executed dir p50 "
                        f"{np.median(dirs[big]) if big.any() else float('nan'):+4.0f} deg")
            print(txt)
        del agent


if __name__ == "__main__":
    main([int(s) for s in sys.argv[1:]] or [0, 1, 4])
