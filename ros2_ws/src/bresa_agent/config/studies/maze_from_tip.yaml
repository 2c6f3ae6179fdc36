# The maze with all five of this implementation's options, none of them in the paper
# (docs/maze_results.md): maze_ours's shielded TD target, 25-tick execution segments and cross-entropy
# loss, the segments' continuation target, and minor actions measured from the tip (env.minor_action:
# from_tip, so that the reflex is asked where the impedance pulls the lagging tip). Otherwise maze_main:
# 12 seeds x 500 episodes, both methods, the model test. The seeds run so far and their figures:
# docs/maze_results.md.
study: maze_from_tip
description: "The maze with maze_ours, the continuation target and minor actions from the tip (ours)"
task: maze
episodes: 500
seeds: 12
methods: [bresa, baseline]
set: []
settings:
  - name: from_tip
    set: [agent.risk_target=shielded, agent.segment_every=25, agent.risk_loss=bce,
          agent.segment_target=continuation, env.minor_action=from_tip, env.speed=0.1, env.action_time=0.75,
          agent.task_action=executed]
model_test: {episodes: 200, methods: [bresa], test_seed: 10000}
