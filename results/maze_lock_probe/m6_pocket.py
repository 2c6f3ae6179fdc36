"""Measurement 2b/4c: at the states the peg actually starts its decisions from near the start (the task
buffer's last 2000 states with x < 0.41 m): Q_risk of a 2 mm first-tick a_hat toward +x (the goal), +-y,
-x; pi_task's sampled share with dx > 0; SAC's Q at the policy's own (intended) action against the stored
(executed) action; and the soft Bellman decomposition of SAC's target there."""
import math
import sys

import numpy as np
import torch

from common import RUN_CONFIG, load_agent
from bresa_agent.tasks import make_env

EPS = RUN_CONFIG.agent.eps_safe
SIZE = RUN_CONFIG.env.minor_action_size


def main(seeds):
    env = make_env(RUN_CONFIG)
    torch.manual_seed(0)
    for seed in seeds:
        agent, _, ck = load_agent(seed, env)
        tb = agent.task_buffer
        n = len(tb)
        obs_n = tb.obs[:n]
        obs = obs_n * agent.norm.obs_scale + agent.norm.obs_center
        near = np.flatnonzero(obs[:, 0] < 0.41)
        idx = near[-2000:]
        print(f"\n=== seed {seed}: {len(near)} of {n} stored decisions start at x < 0.41 m (the start pocket and its first 1 cm); "
              f"using the last {len(idx)} (from decision {idx[0]} on)")
        o = torch.as_tensor(obs_n[idx])
        F = np.linalg.norm(obs[idx, 6:9], axis=1)
        print(f"   their |F| p50 {np.median(F):.1f} N, x p50 {np.median(obs[idx,0]):.4f}, y p50 {np.median(obs[idx,1]):.4f}")
        for name, ang in (("+x (goal)", 0), ("+y", 90), ("-x", 180), ("-y", -90), ("+x+y 45", 45), ("+x-y -45", -45)):
            res = []
            for K in (300.0, 650.0, 1000.0):
                a = np.array([SIZE * math.cos(math.radians(ang)), SIZE * math.sin(math.radians(ang)), K, K])
                an = torch.as_tensor(np.broadcast_to(agent.norm.action(a), (len(idx), 4)).astype(np.float32))
                with torch.no_grad():
                    r = agent.safety_critic.risk_batch(o, an).numpy()
                res.append(f"K={K:.0f}: p50 {np.median(r):.3f}, > eps {np.mean(r > EPS):.2f}")
            print(f"   Q_risk(s, 2 mm a_hat {name:9s}) " + "; ".join(res))
        # same with the force zeroed in the state (is it the force reading that makes +x risky?)
        o0 = obs_n[idx].copy(); o0[:, 6:12] = agent.norm.obs(np.zeros(12))[6:12]
        a = np.array([SIZE, 0.0, 650.0, 650.0])
        an = torch.as_tensor(np.broadcast_to(agent.norm.action(a), (len(idx), 4)).astype(np.float32))
        with torch.no_grad():
            r0 = agent.safety_critic.risk_batch(torch.as_tensor(o0), an).numpy()
        print(f"   ... +x K=650 with the F/T reading zeroed in s: p50 {np.median(r0):.3f}, > eps {np.mean(r0 > EPS):.2f}")
        with torch.no_grad():
            samp, logp = agent.task_policy.actor.sample(o)
            mean = agent.task_policy.actor.mean_action(o)
            q_pi = agent.task_policy.critic(o, samp).min(0).values
            q_mean = agent.task_policy.critic(o, mean).min(0).values
            a_st = torch.as_tensor(tb.action[:n][idx])
            q_st = agent.task_policy.critic(o, a_st).min(0).values
            # soft Bellman target at the stored tuples
            no = torch.as_tensor(tb.next_obs[:n][idx])
            na, nlogp = agent.task_policy.actor.sample(no)
            qn = agent.task_policy.critic_target(no, na).min(0).values
            alpha = agent.task_policy.log_alpha.exp().item()
            r = torch.as_tensor(tb.reward[:n][idx])
            target = r + RUN_CONFIG.agent.gamma_task * (qn - alpha * nlogp)
        pi = samp.numpy(); st = a_st.numpy()
        print(f"   pi_task samples: share dx > 0 {np.mean(pi[:,0] > 0):.3f}; mean normalized dp ({pi[:,0].mean():+.2f}, {pi[:,1].mean():+.2f}), "
              f"|dp| p50 {np.median(np.hypot(pi[:,0],pi[:,1]))*30:.1f} mm; stored (executed) |dp| p50 {np.median(np.hypot(st[:,0],st[:,1]))*30:.1f} mm")
        d_nn = np.array([np.min(np.linalg.norm(st - p, axis=1)) for p in pi[:300]])
        print(f"   distance (normalized units, 4-D) of a pi_task sample to the nearest stored action at these states: p50 {np.median(d_nn):.2f}")
        print(f"   SAC Q: at stored executed a {q_st.mean():+.2f}, at pi(s) samples {q_pi.mean():+.2f}, at mean action {q_mean.mean():+.2f}; "
              f"target r + g(Q'(s',a') - alpha logp') {target.mean():+.2f} (r {r.mean():+.3f}, -alpha logp' {(-alpha*nlogp).mean():+.2f}, Q' {qn.mean():+.2f}); "
              f"discounted sum of r alone <= {r.mean()/(1-RUN_CONFIG.agent.gamma_task):+.2f}")
        # Q at a corner push of growing size: executed-size vs intended-size actions
        d = np.array([-0.7071, 0.7071])
        qs = []
        for mm in (5, 10, 20, 30):
            a = np.array([*(d * mm / 1000), 900.0, 900.0]).clip(-0.03, 1000)
            an = torch.as_tensor(np.broadcast_to(agent.norm.action(a), (len(idx), 4)).astype(np.float32))
            with torch.no_grad():
                qs.append(f"{mm} mm {agent.task_policy.critic(o, an).min(0).values.mean():+.1f}")
        ax = []
        for mm in (5, 10, 20, 30):
            a = np.array([mm / 1000, 0.0, 650.0, 650.0])
            an = torch.as_tensor(np.broadcast_to(agent.norm.action(a), (len(idx), 4)).astype(np.float32))
            with torch.no_grad():
                ax.append(f"{mm} mm {agent.task_policy.critic(o, an).min(0).values.mean():+.1f}")
        print(f"   SAC Q(s, dp into the (-x,+y) corner, K 900): " + ", ".join(qs) + "; along +x, K 650: " + ", ".join(ax))
        del agent


if __name__ == "__main__":
    main([int(s) for s in sys.argv[1:]] or [0, 1, 2, 3, 4])
