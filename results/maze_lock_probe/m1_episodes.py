"""Measurement 1: per-25-episode blocks of each seed's episodes.csv, and episodes 1-30 in detail."""
import csv, sys
import numpy as np

RUN = "/work/maze_run/runs/maze_main/default/bresa"

def load(seed):
    with open(f"{RUN}/seed_{seed}/episodes.csv") as f:
        rows = list(csv.DictReader(f))
    return {k: np.array([float(r[k]) for r in rows]) for k in ("episode", "return", "success", "violation", "decisions", "reflexes", "recoveries")}

for seed in range(5):
    d = load(seed)
    n = len(d["episode"])
    horizon_end = (d["success"] == 0) & (d["violation"] == 0) & (d["decisions"] >= 300)
    print(f"\n=== seed {seed}: {n} episodes, successes {int(d['success'].sum())}, violations {int(d['violation'].sum())}, "
          f"horizon ends {int(horizon_end.sum())}")
    fs = np.flatnonzero(d["success"]); fv = np.flatnonzero(d["violation"])
    print(f"first success ep {int(d['episode'][fs[0]]) if len(fs) else None}, first violation ep {int(d['episode'][fv[0]]) if len(fv) else None}")
    print(" block      succ viol horizon refl/dec  mean_len  mean_ret")
    for b in range(0, n, 25):
        s = slice(b, min(b + 25, n))
        dec = d["decisions"][s].sum()
        print(f" {b+1:3d}-{min(b+25,n):3d}   {int(d['success'][s].sum()):4d} {int(d['violation'][s].sum()):4d} {int(horizon_end[s].sum()):6d}"
              f"   {d['reflexes'][s].sum()/dec:6.3f}   {d['decisions'][s].mean():7.1f}  {d['return'][s].mean():8.2f}")
    print(" ep1-30: ep:outcome(S/V/H)/len/reflexes")
    out = []
    for i in range(min(30, n)):
        o = "S" if d["success"][i] else ("V" if d["violation"][i] else ("H" if d["decisions"][i] >= 300 else "?"))
        out.append(f"{int(d['episode'][i])}:{o}/{int(d['decisions'][i])}/{int(d['reflexes'][i])}")
    print("  " + " ".join(out))
