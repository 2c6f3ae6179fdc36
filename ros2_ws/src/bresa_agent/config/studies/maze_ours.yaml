# The maze with this implementation's three changes to how Q_risk learns, none of them in the paper
# (docs/maze_results.md): the shielded TD target (pi_rec(s') where pi_task(s') is
# risky), the execution's 25-tick segments as Q_risk tuples at the states the reflex asks about, and
# the cross-entropy loss. Otherwise maze_main: 12 seeds x 500 episodes, both methods, the model test.
study: maze_ours
description: "The maze with the shielded target, execution segments and the cross-entropy loss for Q_risk (ours)"
task: maze
episodes: 500
seeds: 12
methods: [bresa, baseline]
set: []
settings:
  - name: ours
    set: [agent.risk_target=shielded, agent.segment_every=25, agent.risk_loss=bce, agent.segment_target=policy,
          env.minor_action=reference, env.speed=0.1, env.action_time=0.75, agent.task_action=executed]
model_test: {episodes: 200, methods: [bresa], test_seed: 10000}
