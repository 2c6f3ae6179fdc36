study: maze_executed
description: 'The maze''s defaults before agent.task_action=intended: maze_main with
  SAC storing the executed a'''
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
- agent.task_action=executed
settings:
- name: default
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
