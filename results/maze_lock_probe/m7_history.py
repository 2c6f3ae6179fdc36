"""Measurement 1b: episodes 1-60 of each seed rebuilt from the task buffer (every decision stored in order;
the checkpoint's rows give each episode's length): the share of decisions that start in the start pocket
(x < 0.400 m, y < -0.07 m: behind the start, against the end cap), the farthest arc reached, where the
violation was, and how many decisions left the pocket toward +x (executed dx > 5 mm from the pocket).
Also the safety buffer: tuples whose state is in the pocket, by the sign of a_hat's dx, and their costs."""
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
        nobs = tb.next_obs[:n] * agent.norm.obs_scale + agent.norm.obs_center
        act = tb.action[:n] * agent.norm.act_scale + agent.norm.act_center
        lens = [int(r["decisions"]) for r in ck["rows"]]
        assert sum(lens) == n, (sum(lens), n)
        pocket = (obs[:, 0] < 0.400) & (obs[:, 1] < -0.07)
        print(f"\n=== seed {seed}: ep: outcome, pocket share, max arc (cm), +x exits from the pocket, arc of violation")
        cells, i = [], 0
        for e, L in enumerate(lens[:60], 1):
            s = slice(i, i + L)
            arc_max = max(layout.project(p[:2])[0] for p in nobs[s][::3]) * 100
            exits = int(np.sum(pocket[s] & (act[s, 0] > 0.005)))
            row = ck["rows"][e - 1]
            o = "S" if row["success"] else ("V" if row["violation"] else "H")
            va = f"{layout.project(nobs[i + L - 1][:2])[0]*100:.0f}" if row["violation"] else "-"
            cells.append(f"{e}:{o} {pocket[s].mean():.2f} {arc_max:.0f} {exits} {va}")
            i += L
        for k in range(0, len(cells), 5):
            print("  " + " | ".join(cells[k:k + 5]))
        # where the violations were, over the whole run
        vi = np.flatnonzero(tb.cost[:n] > 0)
        va = np.array([layout.project(nobs[j][:2])[0] for j in vi]) * 100
        inp = pocket[vi]
        print(f" violations stored: {len(vi)}; in the pocket {inp.sum()}; arc p50 {np.median(va):.0f} cm; "
              f"first 20 arcs (cm) {np.round(va[:20]).astype(int).tolist()}")
        sb = agent.safety_buffer
        m = len(sb)
        so = sb.obs[:m] * agent.norm.obs_scale[None] + agent.norm.obs_center[None]
        sp = (so[:, 0] < 0.400) & (so[:, 1] < -0.07)
        adx = sb.action[:m, 0] * agent.norm.act_scale[0]
        for name, sel in (("a_hat dx > +1 mm", sp & (adx > 0.001)), ("a_hat dx < -1 mm", sp & (adx < -0.001))):
            print(f" safety buffer, state in the pocket, {name}: {sel.sum()} tuples, {int(sb.cost[:m][sel].sum())} with c = 1")
        del agent, so


if __name__ == "__main__":
    main([int(s) for s in sys.argv[1:]] or [0, 1, 2, 3, 4])
