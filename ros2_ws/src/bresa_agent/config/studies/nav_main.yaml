# Fig. 5a / Sec. IV-B.1c: Bresa and the baseline on the navigation task with the paper's values
# (a_max 3, sigma 0.02, per-method discounts from config/nav.yaml), 12 seeds x 120 episodes.
# Paper: Bresa 61.75 successes / 1.08 violations, baseline 12.50 / 2.08 (means over the seeds).
study: nav_main
description: "Fig. 5a: Bresa vs the baseline on the navigation task (Sec. IV-B.1)"
task: nav
episodes: 120          # Sec. IV-B.1b
seeds: 12              # Sec. IV-B.1b: 12 random seeds
methods: [bresa, baseline]
set: []
settings:
  - name: default
    set: []
