# bresa run config; the sha256 of the lines below: b6620c562b6843b236a903436b0cf0af133507062acc94b8842fbbb6d6f2e501
task: nav
method: baseline
episodes: 20
checkpoint_every: 10
env:
  a_max: 3.0
  minor_action_size: 0.2
  sigma: 0.02
  horizon: 500
  layout: nav_layout.yaml
  violation_penalty: 0.0
agent:
  gamma_task: 0.94
  gamma_safe: 0.8
  eps_safe: 0.3
  lr: 0.0003
  safety_lr: 0.001
  batch_size: 256
  buffer_size: 1000000
  hidden:
  - 256
  - 256
  tau: 0.005
  tau_safe: null
  alpha: 0.2
  auto_alpha: true
  recovery_noise: 0.1
  violation_share: 0.1
  pretrain_steps: 10000
  learning_starts: 256
  reward_scale: 0.01
  terminal_on_violation: false
  risk_target: task
  risk_loss: mse
  segment_every: 0
  sac_update: autograd
  safety_update: autograd
  segment_target: policy
offline:
  n_tuples: 100000
  max_consecutive: 10
  minorization: 0.25
  exp_lambda: 1.0
  min_violation_share: 0.05
  seed: null
