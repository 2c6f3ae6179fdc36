study: maze_hypotheses
description: 'Issue 32 section 2: one change at a time to the paper''s maze settings,
  against the control'
task: maze
episodes: 250
seeds:
- 0
- 1
- 2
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
- name: terminal
  set:
  - agent.terminal_on_violation=true
  value: null
- name: penalty_10
  set:
  - env.violation_penalty=10.0
  value: null
- name: target_recovery
  set:
  - agent.risk_target=recovery
  value: null
  methods:
  - bresa
- name: target_shielded
  set:
  - agent.risk_target=shielded
  value: null
  methods:
  - bresa
- name: share_0.01
  set:
  - agent.violation_share=0.01
  value: null
  methods:
  - bresa
- name: safety_lr_3e-4
  set:
  - agent.safety_lr=3e-4
  value: null
  methods:
  - bresa
- name: tau_safe_2e-4
  set:
  - agent.tau_safe=2e-4
  value: null
  methods:
  - bresa
- name: hold_25
  set:
  - env.reflex_hold_ticks=25
  value: null
  methods:
  - bresa
- name: from_tip
  set:
  - env.minor_action=from_tip
  value: null
  methods:
  - bresa
- name: speed_0.05
  set:
  - env.speed=0.05
  - env.action_time=1.5
  value: null
control: paper
