# Issue 35, step 2: which arena candidate becomes the navigation task's default (Sec. IV-A.1: "six
# rectangular obstacles ... forming multiple tight bottlenecks"). Both methods, seeds 0-3, 120 episodes,
# on each candidate of step 1 (bresa_sim/config/nav_layout_bottleneck_{a,b,c}.yaml; their criteria, gaps
# and noise probe in docs/nav_results.md, "Arena candidates"). The default is the candidate where Bresa
# learns (a first success in every seed) and the baseline's violations come from the noise (its
# trajectories show them); the choice is made on this study only, never after the full one.
study: nav_arena
description: "Issue 35: the arena candidates, Bresa vs the baseline, 4 seeds each"
task: nav
episodes: 120          # Sec. IV-B.1b
seeds: 4               # seeds 0-3
methods: [bresa, baseline]
set: []
settings:
  - name: bottleneck_a   # offset gaps: on the line, above it, below it
    set: [env.layout=nav_layout_bottleneck_a.yaml]
  - name: bottleneck_b   # funnels: two stepped walls, throats above and below the line
    set: [env.layout=nav_layout_bottleneck_b.yaml]
  - name: bottleneck_c   # chicane: three walls, every gap off the line, alternating
    set: [env.layout=nav_layout_bottleneck_c.yaml]
