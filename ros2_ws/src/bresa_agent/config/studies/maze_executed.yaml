# The defaults before agent.task_action=intended (docs/maze_results.md, "Why some seeds lock"): maze_main as it
# ran until then, SAC storing the executed action a' (the paper's) for every decision. Its finished seeds are
# kept as the record of those defaults; three of its five Bresa seeds learned early and two locked, which is
# what made `intended` the default (results/maze_lock).
study: maze_executed
description: "The maze's defaults before agent.task_action=intended: maze_main with SAC storing the executed a'"
task: maze
episodes: 500
seeds: 12
methods: [bresa, baseline]
set: [agent.task_action=executed]
settings:
  - name: default
    set: []
model_test: {episodes: 200, methods: [bresa], test_seed: 10000}
perturbation_test: {forces: [5, 10, 20], episodes: 200}
