study: maze_lock
description: 'Issue 32: do the locking seeds of the defaults still lock with a violation
  penalty, or with SAC storing the chosen action?'
task: maze
episodes: 60
seeds:
- 0
- 4
- 1
- 3
methods:
- bresa
set: []
settings:
- name: control
  set: []
  value: null
- name: penalty_terminal
  set:
  - env.violation_penalty=10.0
  - agent.terminal_on_violation=true
  value: null
- name: intended
  set:
  - agent.task_action=intended
  value: null
