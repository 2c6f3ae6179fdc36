"""Figures: (1) SAC's Q (-actor loss) per episode, all seeds; (2) seed 0's rollout (m3_rollout_seed0.csv):
where decisions start, reflexes marked, over the maze walls near the start."""
import csv

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from tb_read import read_scalars

RUN = "/work/maze_run/runs/maze_main/default/bresa"
fig, ax = plt.subplots(1, 2, figsize=(12, 4.5))
for seed in range(5):
    d = read_scalars(f"{RUN}/seed_{seed}/tb")
    e, v = zip(*d["sac/actor_loss"])
    ax[0].plot(e, -np.array(v), label=f"seed {seed}" + (" (locked)" if seed in (0, 4) else ""))
ax[0].set_xscale("log"); ax[0].set_xlabel("episode"); ax[0].set_ylabel("-(SAC actor loss) ~ Q(s, pi(s))")
ax[0].set_title("SAC's Q: runaway in the locked seeds (true return in the pocket ~ -0.5)"); ax[0].legend()
rows = list(csv.DictReader(open("/work/probe/m3_rollout_seed0.csv")))
x = np.array([float(r["x"]) for r in rows]); y = np.array([float(r["y"]) for r in rows])
refl = np.array([r["reason"] == "reflex" for r in rows]); rec = np.array([r["recovery"] == "1" for r in rows])
ax[1].add_patch(plt.Rectangle((0.35, -0.15), 0.025, 0.1, color="0.7"))  # end cap (x < 0.375)
ax[1].axhspan(-0.075, -0.05, color="0.7"); ax[1].axhspan(-0.15, -0.125, color="0.7")
jit = np.random.default_rng(0).normal(0, 2e-4, (2, len(x)))
ax[1].scatter(x[~refl & ~rec] + jit[0][~refl & ~rec], y[~refl & ~rec] + jit[1][~refl & ~rec], s=6, label="pi_task, no reflex")
ax[1].scatter(x[refl] + jit[0][refl], y[refl] + jit[1][refl], s=6, c="r", label="pi_task, reflex fired")
ax[1].scatter(x[rec] + jit[0][rec], y[rec] + jit[1][rec], s=6, c="g", label="pi_rec (after a reflex)")
ax[1].plot([0.4], [-0.1], "k*", ms=12, label="start")
ax[1].annotate("goal direction (+x)", xy=(0.44, -0.1), xytext=(0.405, -0.1), arrowprops=dict(arrowstyle="->"))
ax[1].set_xlim(0.35, 0.45); ax[1].set_ylim(-0.14, -0.06); ax[1].set_aspect("equal")
ax[1].set_title("seed 0, 2 episodes, where each decision starts"); ax[1].legend(fontsize=7, loc="upper right")
fig.tight_layout(); fig.savefig("/work/probe/fig_lock.png", dpi=110)
