"""Measurement 4: the replay buffers of each checkpoint: rewards, where the peg is, costs, segments; the
SAC critic against the buffer's own discounted returns."""
import sys

import numpy as np
import torch

from common import RUN_CONFIG, load_agent
from bresa_agent.tasks import make_env

A = RUN_CONFIG.env.a_max


def denorm_obs(agent, o):
    return o * agent.norm.obs_scale + agent.norm.obs_center


def main(seeds):
    env = make_env(RUN_CONFIG)
    layout = env.layout
    for seed in seeds:
        agent, _, ck = load_agent(seed, env)
        tb, sb = agent.task_buffer, agent.safety_buffer
        n = len(tb)
        r = tb.reward[:n].astype(np.float64)
        obs = denorm_obs(agent, tb.obs[:n].astype(np.float64))
        nobs = denorm_obs(agent, tb.next_obs[:n].astype(np.float64))
        act = tb.action[:n] * agent.norm.act_scale + agent.norm.act_center  # executed action a'
        arcs = np.array([layout.project(p[:2])[0] for p in obs[::10]])
        print(f"\n=== seed {seed}: task buffer {n} (episode {ck['episode']}), safety buffer {len(sb)} (capacity {sb.capacity}, pos {sb.pos})")
        print(f" reward: mean {r.mean():+.3f}, p1 {np.percentile(r,1):+.2f}, p50 {np.median(r):+.3f}, p99 {np.percentile(r,99):+.2f}, max {r.max():+.2f}; "
              f"share r > 0.5: {np.mean(r > 0.5):.3f}; costs {int(tb.cost[:n].sum())}, dones {int(tb.done[:n].sum())}")
        print(f" arc of stored states (every 10th): p10 {np.percentile(arcs,10)*100:.1f} cm, p50 {np.median(arcs)*100:.1f} cm, "
              f"p90 {np.percentile(arcs,90)*100:.1f} cm, max {arcs.max()*100:.1f} cm (length {layout.length*100:.1f} cm)")
        last = slice(max(0, n - 20000), n)
        a_last = np.array([layout.project(p[:2])[0] for p in obs[last][::5]])
        print(f" last 20000 tuples: arc p50 {np.median(a_last)*100:.1f} cm, p90 {np.percentile(a_last,90)*100:.1f} cm; "
              f"x p50 {np.median(obs[last,0]):.4f}, y p50 {np.median(obs[last,1]):.4f}; |F| p50 {np.median(np.linalg.norm(obs[last,6:9],axis=1)):.1f} N, "
              f"p90 {np.percentile(np.linalg.norm(obs[last,6:9],axis=1),90):.1f} N")
        moved = np.hypot(act[last, 0], act[last, 1])
        print(f"   executed |dp| of the last 20000: p10 {np.percentile(moved,10)*1e3:.2f} mm, p50 {np.median(moved)*1e3:.2f} mm, "
              f"share < 0.5 mm {np.mean(moved < 5e-4):.3f}; mean reward {r[last].mean():+.3f}")
        # discounted returns of the stored trajectories (episodes are contiguous, end at done/cost/horizon)
        g = RUN_CONFIG.agent.gamma_task
        ends = np.flatnonzero((tb.done[:n] > 0) | (tb.cost[:n] > 0) | np.r_[np.any(np.abs(obs[1:] - nobs[:-1]) > 1e-6, axis=1), True])
        G = np.zeros(n)
        acc = 0.0
        end_set = np.zeros(n, bool); end_set[ends] = True
        for i in range(n - 1, -1, -1):
            acc = r[i] + (0.0 if end_set[i] else g * acc)
            G[i] = acc
        starts = np.r_[0, ends[:-1] + 1]
        with torch.no_grad():
            o = torch.as_tensor(tb.obs[:n][starts]); a = torch.as_tensor(tb.action[:n][starts])
            q = agent.task_policy.critic(o, a).min(0).values.numpy()
        k = min(50, len(starts))
        print(f" episodes in buffer {len(starts)}; last {k}: discounted return from the start {G[starts][-k:].mean():+.2f}, "
              f"SAC Q(s0, a0 stored) {q[-k:].mean():+.2f}")
        # safety buffer composition
        m = len(sb)
        seg = sb.has_next_action[:m] > 0.5 if sb.has_next_action is not None else np.zeros(m, bool)
        print(f" safety buffer: violations {int(sb.cost[:m].sum())} ({sb.cost[:m].mean()*100:.3f} %), tuples with a stored next a_hat "
              f"(segments, continued) {seg.mean():.3f}")
        del agent


if __name__ == "__main__":
    main([int(s) for s in sys.argv[1:]] or [0, 1, 2, 3, 4])
