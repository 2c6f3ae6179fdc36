"""Measurement 3: a few episodes of a checkpoint's policies as training runs them (Bresa branch of
loops._run_episode: pi_rec after a reflex with its exploration noise, else a sampled pi_task action), with
no learning and nothing stored; one row per decision to m3_rollout_seed<S>.csv.

usage: m3_rollout.py SEED EPISODES [ENV_SEED]"""
import csv
import math
import sys
import time

import numpy as np
import torch

from common import PROBE, RUN_CONFIG, load_agent
from bresa_agent.tasks import make_env
from bresa_controller.reflex import Reflex

EPS = RUN_CONFIG.agent.eps_safe


def main(seed, episodes, env_seed):
    env = make_env(RUN_CONFIG)
    agent, _, ck = load_agent(seed, env)
    torch.manual_seed(env_seed)
    env.reset(seed=env_seed)
    base = env.unwrapped
    base.set_reflex(Reflex(agent.risk, EPS))
    base.control_loop.record = True
    rows = []
    for ep in range(episodes):
        t0 = time.time()
        obs, _ = env.reset()
        reflexed, d = False, 0
        while True:
            use_rec = reflexed
            action = agent.recovery_action(obs, explore=True) if use_rec else agent.task_action(obs)
            start = base.position().copy()
            f0 = float(np.linalg.norm(obs[6:9]))
            nobs, reward, term, trunc, info = env.step(action)
            out = base.last_outcome
            d += 1
            reflexed = out.reflex
            fmax = max((float(np.linalg.norm(s[6:9])) for s in out.states), default=f0)
            first_risk = out.risks[0] if out.risks else math.nan
            rows.append({
                "episode": ep, "decision": d, "x": start[0], "y": start[1], "F0": f0,
                "dx": action[0], "dy": action[1], "K1": action[2], "K2": action[3],
                "recovery": int(use_rec), "reason": out.reason.value, "minor_steps": out.minor_steps,
                "first_risk": first_risk, "trip_risk": out.reflex_risk if out.reflex_risk is not None else math.nan,
                "ex_dx": out.executed_action[0], "ex_dy": out.executed_action[1],
                "x1": nobs[0], "y1": nobs[1], "F1": float(np.linalg.norm(nobs[6:9])), "Fmax": fmax,
                "reward": reward, "cost": info["cost"], "success": int(info["success"]),
            })
            obs = nobs
            if term or trunc or info["error"]:
                break
        print(f"seed {seed} episode {ep}: {d} decisions, reflexes {sum(r['reason']=='reflex' for r in rows if r['episode']==ep)}, "
              f"success {int(info['success'])}, violation {int(info['violation'])}, {time.time()-t0:.0f} s", flush=True)
    with open(PROBE / f"m3_rollout_seed{seed}.csv", "w", newline="") as f:
        w = csv.DictWriter(f, list(rows[0]))
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})


if __name__ == "__main__":
    main(int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3]) if len(sys.argv) > 3 else 1000)
