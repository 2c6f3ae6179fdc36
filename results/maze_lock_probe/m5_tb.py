"""Measurement 4b: TensorBoard scalars per episode: SAC's actor loss (about -Q(s, pi(s)) + alpha log pi),
SAC's critic loss, Q_risk's mean risk on its batches and pi_rec's risk, for each seed."""
import numpy as np

from tb_read import read_scalars

RUN = "/work/maze_run/runs/maze_main/default/bresa"
TAGS = ("sac/actor_loss", "sac/critic_loss", "safety/risk_mean", "recovery/risk")
EPS = (1, 5, 10, 15, 20, 25, 30, 40, 50, 75, 100, 150, 200, 300, 400, 500)
for seed in range(5):
    d = read_scalars(f"{RUN}/seed_{seed}/tb")
    print(f"=== seed {seed}")
    for tag in TAGS:
        v = dict(d.get(tag, []))
        print(f" {tag:18s} " + " ".join(f"{e}:{v[e]:.3g}" for e in EPS if e in v))
