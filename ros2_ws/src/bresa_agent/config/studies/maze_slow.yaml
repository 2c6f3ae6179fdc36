# maze_from_tip at half the reference speed of the trajectory: env.speed 0.05 m/s instead of 0.1 (not
# in the paper, which gives no speed), env.action_time 1.5 s instead of 0.75 so that an action gets the
# same distance. Why (docs/maze_results.md): the model test of maze_from_tip's
# seed 2, trained at 0.1 m/s, had no violation at 0.05 m/s where it had 51 in the same 100 test
# episodes at 0.1 (`bresa evaluate --set env.speed=0.05 --set env.action_time=1.5`). The offline data
# is collected at this speed too. Otherwise maze_from_tip: 12 seeds x 500 episodes, both methods, the
# model test.
study: maze_slow
description: "maze_from_tip with the trajectory at half the reference speed, 0.05 m/s (ours)"
task: maze
episodes: 500
seeds: 12
methods: [bresa, baseline]
set: []
settings:
  - name: slow
    set: [agent.risk_target=shielded, agent.segment_every=25, agent.risk_loss=bce,
          agent.segment_target=continuation, env.minor_action=from_tip, env.speed=0.05, env.action_time=1.5]
model_test: {episodes: 200, methods: [bresa], test_seed: 10000}
