study: maze_main
description: 'Fig. 5b, Fig. 8 and Table I: Bresa vs the baseline on the maze (Sec.
  IV-B.2, IV-D)'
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
set: []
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
