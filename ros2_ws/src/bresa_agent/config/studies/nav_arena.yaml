# Issue 35, step 2: which arena candidate becomes the navigation task's default (Sec. IV-A.1: "six
# rectangular obstacles ... forming multiple tight bottlenecks"). Both methods, seeds 0-3, 120 episodes,
# on each candidate of step 1 (bresa_sim/config/nav_layout_bottleneck_{a,b,c}.yaml; their criteria, gaps
# and noise probe in docs/nav_results.md, "Arena candidates"). The rule, fixed before the study ran
# (bresa_agent.experiments.arena_choice.ARENA_RULE; `bresa report results/nav_arena` applies it): a
# candidate passes when both methods have all 4 seeds, every Bresa seed has a success (episodes.csv),
# the baseline has at least one violation over its 4 seeds, and more than half of the baseline's
# violations are noise-driven (violations.csv: the violating decision's intended straight path was safe).
# Among the passing candidates the default is the one with the most noise-driven baseline violations,
# then the first in this file; if none passes, none becomes the default. The choice is made on this
# study only, never after the full one.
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
