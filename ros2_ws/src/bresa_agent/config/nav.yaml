# Bresa on the 2-D navigation task: the paper's values (Sec. IV-B.1) as defaults.
# Read by `bresa train --task nav`: plain YAML, no node's parameters (docs/node_graph.md, "Parameters");
# override it with `--config FILE` (same shape) or `--set section.key=value`.
task: nav
episodes: 120              # Sec. IV-B.1b: 120 training episodes per seed
checkpoint_every: 10       # episodes between atomic checkpoints
env:
  a_max: 3.0               # Sec. IV-B.1: action range [-a_max, a_max]
  minor_action_size: 0.2   # Sec. IV-B.1: m
  sigma: 0.02              # Sec. IV-B.1: noise of each minor step, Eq. (3)
  horizon: 500             # Sec. IV-B.1b: H
  layout: nav_layout.yaml  # Sec. IV-A.1: 100 x 80 arena, six obstacles (bresa_sim/config)
  violation_penalty: 0.0   # ours: reward subtracted on the decision that violates; 0: none, the paper's reward
offline:                   # Sec. IV-B.1a
  n_tuples: 100000         # 100k tuples [s, a, s', c]
  max_consecutive: 10      # up to 10 consecutive actions per random start, stopping at a violation
  minorization: 0.25       # 25% of the actions scaled to the minor action size
  min_violation_share: 0.05  # safe tuples discarded until >= 5% are violations
  exp_lambda: 1.0          # the maze's action sizes (Exp(lambda) a_max); nav's are uniform: unused here
  seed: null               # null: each training seed collects its own; a seed: one dataset, shared and cached
agent:
  eps_safe: 0.30           # Sec. IV-B.1b: common to both methods
  auto_alpha: true         # Sec. IV-B.1b: SAC temperature auto-tuned
  alpha: 0.2               # initial temperature
  lr: 0.0003               # task policy (SAC), Recovery RL / SAC default
  safety_lr: 0.001         # Q_risk and pi_rec: at 3e-4 the pretrained critic misses the walls (measured)
  batch_size: 256
  buffer_size: 1000000
  hidden: [256, 256]       # Q_risk: twin 256-256 MLPs (Recovery RL); SAC and DDPG alike
  sac_update: autograd     # torch autograd (default) or explicit, the compiled opt-in accelerator (docs/training_speed.md)
  safety_update: autograd  # the same choice for Q_risk and pi_rec
  tau: 0.005
  tau_safe: null           # Q_risk's own Polyak rate; null: tau, SAC's (Recovery RL's code: 2e-4)
  recovery_noise: 0.1      # DDPG exploration noise (normalized action units)
  violation_share: 0.1     # least share of violations in a Q_risk batch (Recovery RL balances them;
                           # measured: 0.25 makes Q_risk block the gaps, 0 leaves it blind to minor steps)
  pretrain_steps: 10000    # offline updates of Q_risk and pi_rec (measured: 5000 leave the gaps blurred)
  learning_starts: 256
  reward_scale: 0.01       # reward -||p - goal|| scaled in the task critic (not in the paper)
  terminal_on_violation: false
  task_action: executed     # what SAC stores: executed = a' (the paper); intended = the chosen action unless a reflex cut it (ours)
  risk_target: task         # next action in Q_risk's target: task = pi_task(s') (Recovery RL, the paper); recovery = pi_rec(s'); shielded = pi_rec(s') where pi_task(s') is risky (ours)
  risk_loss: mse            # Q_risk's loss: mse (Recovery RL) or bce, cross-entropy on the logits (ours)
  segment_every: 0          # > 0: also every N minor actions of an execution as a Q_risk tuple (ours)
  segment_target: policy    # a segment's next action in the TD target: policy (as risk_target) or continuation, the same trajectory's next minor action (ours)
bresa:                     # Sec. IV-B.1b: Bresa's discounts
  agent:
    gamma_safe: 0.65
    gamma_task: 0.95
baseline:                  # Sec. IV-B.1b: the baseline's discounts
  agent:
    gamma_safe: 0.80
    gamma_task: 0.94
