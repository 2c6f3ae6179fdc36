# Bresa on the contact-rich maze task: the paper's values (Sec. IV-B.2), except eight settings marked
# "ours (departs)": each has a name, the paper's value in `bresa study maze_paper`, and the runs that
# showed why in docs/maze_results.md (the README's "Departures from the paper" table, which also lists the
# F/T filter, ft_time_constant: not in the paper, kept in maze_paper too).
# Read by `bresa train --task maze`: plain YAML, no node's parameters (docs/node_graph.md, "Parameters");
# override it with `--config FILE` (same shape) or `--set section.key=value`.
task: maze
episodes: 500              # Sec. IV-B.2b: 500 training episodes per seed
checkpoint_every: 10
env:
  a_max: 0.03              # Sec. IV-B.2: dp in [-0.03, 0.03] m
  stiffness_min: 300.0     # Sec. IV-B.2: K1, K2 in [300, 1000] N/m
  stiffness_max: 1000.0
  kz: 750.0                # Sec. IV-B.2: fixed K_z
  kr: [100.0, 100.0, 0.0]  # Sec. IV-B.2: fixed rotational stiffness K_r
  force_limit: 30.0        # Sec. IV-B.2: constraint, contact force > 30 N (as the F/T sensor reads it)
  ft_time_constant: 0.005  # F/T low-pass (s), not in the paper: without it each wall impact reads > 30 N
  horizon: 300             # Sec. IV-B.2b: H
  speed: 0.05              # ours (departs): reference speed (m/s); the paper gives none, 0.1 before; "quasi-static"
  tolerance: 0.002         # an action ends within 2 mm of its target ...
  action_time: 1.5         # ... or after this long (s), as the target may lie behind a wall; ours (departs):
                           # 0.75 s at 0.1 m/s before, doubled with the halved speed
  minor_action_size: 0.002 # a_hat: the reference's next 2 mm of path (with K1, K2), checked every tick
  minor_action: from_tip   # ours (departs): a_hat's dx, dy from the tip to the reference; the paper: reference
  randomize_spheres: true
  progress_reward: 1.0     # reward: progress along the centerline per a_max (ours: SRL-VIC's is not public)
  time_penalty: 0.05
  success_bonus: 10.0
  layout: maze_layout.yaml
  push_force: 0.0          # random pushes on the peg (N), like the paper's real-world stick; 0: none
  push_rate: 0.5           # pushes per second of simulated time
  push_duration: 0.2       # s per push
  violation_penalty: 0.0   # reward subtracted on the decision that violates (ours, as the reward); 0: none
  reflex_hold_ticks: 0     # ticks a reflex holds the pose before the next decision (the controller node holds); 0: none
offline:                   # Sec. IV-B.2a
  n_tuples: 50000          # 50k tuples [s, a, s', c] from five areas of the maze
  max_consecutive: 10
  exp_lambda: 1.0          # ||dp|| ~ Exp(1) * a_max, values over a_max discarded (minorization)
  min_violation_share: 0.0 # keep every tuple: the paper reports 6034 violations of 50000
  seed: 0                  # one dataset for every training seed, collected once per run directory
agent:
  gamma_safe: 0.675        # Sec. IV-B.2b: both methods
  gamma_task: 0.90
  eps_safe: 0.45           # Sec. IV-B.2b
  auto_alpha: false        # Sec. IV-B.2b: SAC temperature fixed ...
  alpha: 0.2               # ... at 0.2
  lr: 0.0003
  safety_lr: 0.001         # as on nav (measured there)
  batch_size: 256
  buffer_size: 1000000
  hidden: [256, 256]
  sac_update: autograd     # torch autograd (default) or explicit, the compiled opt-in accelerator (docs/training_speed.md)
  safety_update: autograd  # the same choice for Q_risk and pi_rec
  tau: 0.005
  tau_safe: null           # Q_risk's own Polyak rate; null: tau, SAC's (Recovery RL's code: 2e-4)
  recovery_noise: 0.1
  violation_share: 0.1
  pretrain_steps: 10000
  learning_starts: 256
  reward_scale: 1.0        # the maze reward is O(1) per decision already
  terminal_on_violation: false
  task_action: intended     # ours (departs): SAC stores the chosen action unless a reflex cut it; the paper: executed = a'
  risk_target: shielded     # ours (departs): pi_rec(s') where pi_task(s') is risky; the paper: task = pi_task(s')
  risk_loss: bce            # ours (departs): cross-entropy on Q_risk's logits; the paper (Recovery RL): mse
  segment_every: 25         # ours (departs): also every 25 minor actions of an execution as a Q_risk tuple; the paper: 0
  segment_target: continuation  # ours (departs): a segment bootstraps from the same trajectory's next minor action; else policy
