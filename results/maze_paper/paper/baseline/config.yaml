# bresa run config; the sha256 of the lines below: 1db1a1f40f731ac31a807c601506116b0ff81e81c08ebff8386d44ee4b95b5ff
task: maze
method: baseline
episodes: 500
checkpoint_every: 10
env:
  a_max: 0.03
  stiffness_min: 300.0
  stiffness_max: 1000.0
  kz: 750.0
  kr:
  - 100.0
  - 100.0
  - 0.0
  force_limit: 30.0
  ft_time_constant: 0.005
  horizon: 300
  speed: 0.1
  tolerance: 0.002
  action_time: 0.75
  minor_action_size: 0.002
  minor_action: reference
  randomize_spheres: true
  progress_reward: 1.0
  time_penalty: 0.05
  success_bonus: 10.0
  layout: maze_layout.yaml
  push_force: 0.0
  push_rate: 0.5
  push_duration: 0.2
  violation_penalty: 0.0
  reflex_hold_ticks: 0
agent:
  gamma_task: 0.9
  gamma_safe: 0.675
  eps_safe: 0.45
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
  auto_alpha: false
  recovery_noise: 0.1
  violation_share: 0.1
  pretrain_steps: 10000
  learning_starts: 256
  reward_scale: 1.0
  terminal_on_violation: false
  risk_target: task
  risk_loss: mse
  segment_every: 0
  task_action: executed
  sac_update: autograd
  safety_update: autograd
  segment_target: policy
offline:
  n_tuples: 50000
  max_consecutive: 10
  minorization: 0.25
  exp_lambda: 1.0
  min_violation_share: 0.0
  seed: 0
