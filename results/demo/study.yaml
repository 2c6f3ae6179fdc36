study: demo
description: 'make demo: Bresa vs the baseline, nav, 2 seeds x 20 episodes (not a
  result)'
task: nav
episodes: 20
seeds:
- 0
- 1
methods:
- bresa
- baseline
set: []
settings:
- name: default
  set: []
  value: null
