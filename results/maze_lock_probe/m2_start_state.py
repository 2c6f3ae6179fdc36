"""Measurement 2: Q_risk, pi_task, pi_rec and SAC's Q at the maze start state, per seed's checkpoint.

The reflex asks Q_risk(s_hat, a_hat) of each minor action: at an action's first tick (from_tip) a_hat =
(min(2 mm, |dp|) along dp, K1, K2); a full action dp (up to 30 mm) is what the offline tuples and the
decision transitions store. Both grids are reported."""
import math
import sys

import numpy as np
import torch

from common import RUN_CONFIG, load_agent
from bresa_agent.tasks import make_env

EPS = RUN_CONFIG.agent.eps_safe
A = RUN_CONFIG.env.a_max
SIZE = RUN_CONFIG.env.minor_action_size
KS = (300.0, 650.0, 1000.0)


def risk(agent, obs, actions):
    o = torch.as_tensor(agent.norm.obs(np.broadcast_to(obs, (len(actions), len(obs)))), dtype=torch.float32)
    a = torch.as_tensor(agent.norm.action(np.asarray(actions)), dtype=torch.float32)
    with torch.no_grad():
        return agent.safety_critic.risk_batch(o, a).numpy()


def sac_q(agent, obs, actions):
    o = torch.as_tensor(agent.norm.obs(np.broadcast_to(obs, (len(actions), len(obs)))), dtype=torch.float32)
    a = torch.as_tensor(agent.norm.action(np.asarray(actions)), dtype=torch.float32)
    with torch.no_grad():
        return agent.task_policy.critic(o, a).min(0).values.numpy()


def first_minor(action):
    """a_hat at the first tick of ``action`` from rest (from_tip: the reference SIZE ahead, from the tip)."""
    dp = np.asarray(action[:2], float)
    n = np.linalg.norm(dp)
    return np.array([*(dp / n * min(SIZE, n) if n > 0 else dp), action[2], action[3]])


def deg(v):
    return math.degrees(math.atan2(v[1], v[0]))


def main(seeds):
    env = make_env(RUN_CONFIG)
    starts = [env.reset(seed=k)[0].astype(np.float64) for k in (0, 1, 2)]
    print(f"start obs spread over 3 resets: {np.abs(starts[0] - starts[1]).max():.2e}, {np.abs(starts[0] - starts[2]).max():.2e}")
    s0 = starts[0]
    g = np.linspace(-A, A, 21)
    full = np.array([(x, y, k1, k2) for x in g for y in g for k1 in KS for k2 in KS])
    ang = np.linspace(-math.pi, math.pi, 72, endpoint=False)
    minor = np.array([(SIZE * math.cos(t), SIZE * math.sin(t), k1, k2) for t in ang for k1 in KS for k2 in KS])
    for seed in seeds:
        agent, _, ck = load_agent(seed, env)
        rf, rm = risk(agent, s0, full), risk(agent, s0, minor)
        print(f"\n=== seed {seed} (checkpoint after episode {ck['episode']}, {agent.updates} updates)")
        print(f" Q_risk over full dp grid (21x21 dx,dy x 9 K): share > eps {np.mean(rf > EPS):.3f}, "
              f"median {np.median(rf):.3f}, min {rf.min():.3f}, max {rf.max():.3f}")
        # by direction of the full grid (dx, dy of |dp| >= 10 mm)
        mag = np.hypot(full[:, 0], full[:, 1])
        for name, sel in (("+x (toward goal)", (full[:, 0] > 0.005) & (np.abs(full[:, 1]) <= 0.5 * full[:, 0])),
                          ("-x (end cap)", (full[:, 0] < -0.005) & (np.abs(full[:, 1]) <= -0.5 * full[:, 0])),
                          ("+y wall", (full[:, 1] > 0.005) & (np.abs(full[:, 0]) <= 0.5 * full[:, 1])),
                          ("-y wall", (full[:, 1] < -0.005) & (np.abs(full[:, 0]) <= -0.5 * full[:, 1])),
                          ("|dp|<5mm", mag < 0.005)):
            print(f"   {name:18s}: share > eps {np.mean(rf[sel] > EPS):.3f}, median {np.median(rf[sel]):.3f}")
        print(f" Q_risk over first-tick a_hat (2 mm, 72 directions x 9 K): share > eps {np.mean(rm > EPS):.3f}, "
              f"median {np.median(rm):.3f}, max {rm.max():.3f}")
        by_dir = rm.reshape(72, 9).max(1)
        risky = ang[by_dir > EPS]
        print(f"   directions (deg) with any K risky: {np.round(np.degrees(risky)).astype(int).tolist()}")
        # pi_task
        o = torch.as_tensor(agent.norm.obs(s0), dtype=torch.float32).unsqueeze(0)
        with torch.no_grad():
            mu, log_std = agent.task_policy.actor._dist(o)
        det = agent.task_action(s0, deterministic=True)
        print(f" pi_task mean action: dx {det[0]*1e3:+.1f} mm, dy {det[1]*1e3:+.1f} mm (dir {deg(det):+.0f} deg, "
              f"|dp| {np.hypot(*det[:2])*1e3:.1f} mm), K1 {det[2]:.0f}, K2 {det[3]:.0f}; "
              f"pre-tanh mu {np.round(mu[0].numpy(), 2).tolist()}, std {np.round(log_std[0].exp().numpy(), 3).tolist()}")
        print(f"   Q_risk(s0, dp) {risk(agent, s0, [det])[0]:.4f}; Q_risk(s0, first a_hat) {risk(agent, s0, [first_minor(det)])[0]:.4f}; "
              f"SAC Q(s0, dp) {sac_q(agent, s0, [det])[0]:.2f}")
        torch.manual_seed(seed)
        samples = np.array([agent.task_action(s0) for _ in range(1000)])
        rs = risk(agent, s0, samples)
        rs_m = risk(agent, s0, np.array([first_minor(a) for a in samples]))
        fx = np.mean(samples[:, 0] > 0)
        print(f"   1000 sampled pi_task actions: share with dx > 0 {fx:.2f}; Q_risk(dp) > eps {np.mean(rs > EPS):.3f}; "
              f"Q_risk(first a_hat) > eps {np.mean(rs_m > EPS):.3f}; mean dp ({samples[:,0].mean()*1e3:+.1f}, {samples[:,1].mean()*1e3:+.1f}) mm")
        rec = agent.recovery_action(s0, explore=False)
        print(f" pi_rec action: dx {rec[0]*1e3:+.1f} mm, dy {rec[1]*1e3:+.1f} mm (dir {deg(rec):+.0f} deg), K1 {rec[2]:.0f}, K2 {rec[3]:.0f}; "
              f"Q_risk(dp) {risk(agent, s0, [rec])[0]:.4f}, Q_risk(first a_hat) {risk(agent, s0, [first_minor(rec)])[0]:.4f}; "
              f"SAC Q {sac_q(agent, s0, [rec])[0]:.2f}")
        # SAC Q at the start over directions (|dp| = a_max along +x, etc.) at the policy's K
        dirs = {"+x": (A, 0), "-x": (-A, 0), "+y": (0, A), "-y": (0, -A)}
        qs = sac_q(agent, s0, [(dx, dy, det[2], det[3]) for dx, dy in dirs.values()])
        print("   SAC Q(s0, a_max along ...): " + ", ".join(f"{k} {q:.2f}" for k, q in zip(dirs, qs)))
        del agent


if __name__ == "__main__":
    main([int(s) for s in sys.argv[1:]] or [0, 1, 2, 3, 4])
