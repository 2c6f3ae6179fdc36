study: maze_paper
description: 'The maze with the paper''s learning settings (Sec. IV-B.2): the control
  for maze_main''s departures'
task: maze
episodes: 500
seeds:
- 0
- 1
- 2
- 3
- 4
- 5
- 6
- 7
- 8
- 9
- 10
- 11
methods:
- bresa
- baseline
set:
- agent.risk_target=task
- agent.risk_loss=mse
- agent.segment_every=0
- agent.segment_target=policy
- env.minor_action=reference
- env.speed=0.1
- env.action_time=0.75
- agent.task_action=executed
settings:
- name: paper
  set: []
  value: null
model_test:
  episodes: 200
  methods:
  - bresa
  test_seed: 10000
perturbation_test:
  forces:
  - 5
  - 10
  - 20
  episodes: 200
