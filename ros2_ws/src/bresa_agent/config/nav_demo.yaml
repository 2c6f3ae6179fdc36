# `make demo`: the paper's navigation settings (nav.yaml) with fewer episodes, so that both methods
# train two seeds each in about ten minutes on two cores. The full study is 120 episodes x 12 seeds.
episodes: 20
env:
  layout: nav_layout.yaml  # pinned to the arena results/demo was trained on: a switch of the default
                           # (issue 35, docs/nav_results.md "Step 3") does not change `make demo`
