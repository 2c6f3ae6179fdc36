# Issue 32, section 2: why the paper's learning settings fail on the maze (scene v2), one cheap test per
# hypothesis. The base is maze_paper's (every departure of config/maze.yaml set back); each setting changes
# one thing, so each is read against `paper`, the control. Seeds 0-2 x 250 episodes (half the paper's
# length: enough to see whether a change moves the successes and violations), no model test.
# Commands and results: docs/maze_results.md, "Why the paper's settings fail: hypotheses".
#
# Both methods are listed, but only some settings need the baseline; the others list `methods: [bresa]`:
# - paper, terminal, penalty_10 and speed_0.05 change what SAC learns or how every action runs, for the
#   baseline too: its runs say whether the change helps without the reflex.
# - target_*, share_0.01, safety_lr_3e-4 and tau_safe_2e-4 change how Q_risk learns; the question is why
#   Bresa's reflex holds the arm still, so Bresa alone (the baseline's once-per-decision check would be a
#   second question).
# - hold_25 and from_tip change only what the reflex does: the baseline has none, its runs would be the
#   control's.
study: maze_hypotheses
description: "Issue 32 section 2: one change at a time to the paper's maze settings, against the control"
task: maze
episodes: 250
seeds: [0, 1, 2]
methods: [bresa, baseline]
set: [agent.risk_target=task, agent.risk_loss=mse, agent.segment_every=0, agent.segment_target=policy,
      env.minor_action=reference, env.speed=0.1, env.action_time=0.75, agent.task_action=executed]
control: paper                   # `bresa report` reads every other setting against it
settings:
  - name: paper                  # the control: maze_paper's settings, 250 episodes
    set: []
  # SAC has no reason to avoid a violation: it bootstraps through it, and the reward has no penalty
  - name: terminal
    set: [agent.terminal_on_violation=true]
  - name: penalty_10             # ours (SRL-VIC's reward is not public): a violation costs what the goal's
    set: [env.violation_penalty=10.0]   # success_bonus earns (10); the offline data is the control's (its
                                        # learners, Q_risk and pi_rec, never read the reward)
  # Q_risk's target action: pi_task(s') is the control's (Recovery RL's code)
  - name: target_recovery        # pi_rec(s'): "DDPG is used for recovery policy and safety critic model"
    set: [agent.risk_target=recovery]
    methods: [bresa]
  - name: target_shielded        # ours: pi_rec(s') where pi_task(s') is rated above eps_safe
    set: [agent.risk_target=shielded]
    methods: [bresa]
  # Q_risk's calibration
  - name: share_0.01             # the offline data holds about 1% violations; 0.1 (the control) inflates them
    set: [agent.violation_share=0.01]
    methods: [bresa]
  - name: safety_lr_3e-4         # SAC's rate, against the control's 1e-3 (measured on nav)
    set: [agent.safety_lr=3e-4]
    methods: [bresa]
  - name: tau_safe_2e-4          # Recovery RL's own Polyak rate for Q_risk; the control shares SAC's 5e-3
    set: [agent.tau_safe=2e-4]
    methods: [bresa]
  # A reflex takes no time in training: the controller node holds from the reflex until the next action
  # arrives, one decision of the agent in real time (in graph training its update and forward passes:
  # `bresa bench train` prints agent updates/s). 25 ticks (25 ms) is our round figure for that decision.
  - name: hold_25
    set: [env.reflex_hold_ticks=25]
    methods: [bresa]
  # The execution: a_hat from the tip, and half the reference speed ("quasi-static conditions"), each alone
  - name: from_tip
    set: [env.minor_action=from_tip]
    methods: [bresa]
  - name: speed_0.05             # action_time doubled with it (as in maze.yaml), so that an action gets as far
    set: [env.speed=0.05, env.action_time=1.5]
