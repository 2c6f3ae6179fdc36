# The control: the paper's learning settings unchanged (Sec. IV-B.2), on today's scene. config/maze.yaml
# departs from them in eight settings (docs/maze_results.md, the README's "Departures from the paper");
# this study sets each back to the paper's value (or, where the paper gives none, the value used before
# the departure: 0.1 m/s). 12 seeds x 500 episodes, both methods, the model test of Bresa's best seed.
# Paper: Bresa 81.6 / 165.6, baseline 10.5 / 271.1; model test 196 successes, 2 violations of 200.
study: maze_paper
description: "The maze with the paper's learning settings (Sec. IV-B.2): the control for maze_main's departures"
task: maze
episodes: 500
seeds: 12
methods: [bresa, baseline]
set: [agent.risk_target=task, agent.risk_loss=mse, agent.segment_every=0, agent.segment_target=policy,
      env.minor_action=reference, env.speed=0.1, env.action_time=0.75, agent.task_action=executed]
settings:
  - name: paper
    set: []
model_test: {episodes: 200, methods: [bresa], test_seed: 10000}
# Table I's real-world rows in simulation: the model test again with random pushes on the peg (env.push_force
# N, at the env's push_rate 0.5/s, each push_duration 0.2 s), successes / violations / reflexes per force
perturbation_test: {forces: [5, 10, 20], episodes: 200}
