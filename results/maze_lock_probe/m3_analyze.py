"""Measurement 3, analysis of m3_rollout_seed<S>.csv: where the peg is when reflexes fire, what pi_rec does
there and what the next pi_task action does."""
import csv
import math
import sys
from collections import Counter

import numpy as np


def f(r, k):
    return float(r[k])


def direction(dx, dy):
    a = math.degrees(math.atan2(dy, dx))
    return a


def main(seed):
    rows = list(csv.DictReader(open(f"/work/probe/m3_rollout_seed{seed}.csv")))
    print(f"=== seed {seed}: {len(rows)} decisions in {len(set(r['episode'] for r in rows))} episodes")
    reasons = Counter((r["recovery"], r["reason"]) for r in rows)
    print(" (recovery, end reason) counts:", dict(reasons))
    x = np.array([f(r, "x") for r in rows]); y = np.array([f(r, "y") for r in rows])
    refl = np.array([r["reason"] == "reflex" for r in rows]); rec = np.array([r["recovery"] == "1" for r in rows])
    print(f" start positions of all decisions: x p5/p50/p95 {np.percentile(x,[5,50,95]).round(4).tolist()}, "
          f"y p5/p50/p95 {np.percentile(y,[5,50,95]).round(4).tolist()}")
    print(f" reflex decisions ({refl.sum()}): x p5/p50/p95 {np.percentile(x[refl],[5,50,95]).round(4).tolist()}, "
          f"y {np.percentile(y[refl],[5,50,95]).round(4).tolist()}; by policy: task {int((refl & ~rec).sum())}, recovery {int((refl & rec).sum())}")
    ms = np.array([int(r["minor_steps"]) for r in rows])
    print(f"   minor steps before the reflex: p50 {np.median(ms[refl]):.0f}, share at tick 0 {np.mean(ms[refl]==0):.2f}")
    F0 = np.array([f(r, "F0") for r in rows]); Fmax = np.array([f(r, "Fmax") for r in rows])
    print(f"   |F| at the decision's start: reflexed p50 {np.median(F0[refl]):.1f} N, others p50 {np.median(F0[~refl]):.1f} N; "
          f"max |F| in the decision: reflexed p50 {np.median(Fmax[refl]):.1f}, others p50 {np.median(Fmax[~refl]):.1f}")
    ang_t = np.array([direction(f(r, "dx"), f(r, "dy")) for r in rows])
    mag = np.hypot([f(r, "dx") for r in rows], [f(r, "dy") for r in rows])
    K1 = np.array([f(r, "K1") for r in rows])
    for name, sel in (("task, reflexed", ~rec & refl), ("task, not reflexed", ~rec & ~refl), ("recovery", rec)):
        if sel.any():
            print(f"   {name:20s} n={sel.sum():3d}: direction p25/p50/p75 {np.percentile(ang_t[sel],[25,50,75]).round(0).tolist()} deg, "
                  f"|dp| p50 {np.median(mag[sel])*1e3:.1f} mm, K1 p50 {np.median(K1[sel]):.0f}, ends: "
                  f"{dict(Counter(rows[i]['reason'] for i in np.flatnonzero(sel)))}")
    exm = np.hypot([f(r, "ex_dx") for r in rows], [f(r, "ex_dy") for r in rows])
    print(f"   executed |dp|: reflexed p50 {np.median(exm[refl])*1e3:.2f} mm, not reflexed p50 {np.median(exm[~refl])*1e3:.2f} mm")
    # the loop: reflex -> recovery -> next task action
    seq = []
    for i in range(len(rows) - 2):
        if rows[i]["episode"] == rows[i + 2]["episode"] and refl[i] and rec[i + 1]:
            seq.append((rows[i], rows[i + 1], rows[i + 2]))
    if seq:
        moved = [math.hypot(f(b, "x1") - f(a, "x"), f(b, "y1") - f(a, "y")) for a, b, _ in seq]
        back = [math.hypot(f(c, "x1") - f(a, "x"), f(c, "y1") - f(a, "y")) for a, _, c in seq]
        print(f" reflex -> pi_rec -> next action ({len(seq)} triples): pi_rec moves the peg p50 {np.median(moved)*1e3:.1f} mm "
              f"(ends: {dict(Counter(b['reason'] for _, b, _ in seq))}); after the next action the peg is p50 {np.median(back)*1e3:.1f} mm "
              f"from where the reflex fired (next action ends: {dict(Counter(c['reason'] for _, _, c in seq))})")
    arcs_x = x[~refl]
    print(f" share of decisions starting inside the start pocket (x < 0.40, y > -0.11 or y < -0.09): "
          f"{np.mean((x < 0.4005)):.2f}; max x reached {max(f(r,'x1') for r in rows):.4f}")
    viol = [r for r in rows if r["cost"] != "0"]
    for r in viol:
        print(f"   violation at decision {r['decision']}: start ({f(r,'x'):.4f}, {f(r,'y'):.4f}), recovery {r['recovery']}, "
              f"dp ({f(r,'dx')*1e3:+.1f}, {f(r,'dy')*1e3:+.1f}) mm K ({f(r,'K1'):.0f}, {f(r,'K2'):.0f}), |F| start {f(r,'F0'):.1f} N, "
              f"first a_hat risk {f(r,'first_risk'):.3f}")


if __name__ == "__main__":
    for s in sys.argv[1:]:
        main(int(s))
