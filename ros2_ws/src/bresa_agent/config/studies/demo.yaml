# `make demo`'s runs as a study: the paper's navigation settings (config/nav.yaml) with 20 episodes instead
# of 120, seeds 0 and 1, both methods (config/nav_demo.yaml is the same run for `bresa train`). Not a
# result of the paper: the README's figure of what `make demo` shows, regenerated from results/demo by
# `bresa report results/demo`.
study: demo
description: "make demo: Bresa vs the baseline, nav, 2 seeds x 20 episodes (not a result)"
task: nav
episodes: 20
seeds: [0, 1]
methods: [bresa, baseline]
set: [env.layout=nav_layout.yaml]  # pinned, as in config/nav_demo.yaml: results/demo's arena
