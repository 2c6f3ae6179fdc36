# Issue 32, section 3: each departure of config/maze.yaml from the paper, taken back alone, on scene v2.
# maze_hypotheses adds one change at a time to the paper's settings (why they fail); this study removes one
# departure at a time from the shipped defaults (what each one is for), so that every row of the README's
# "Departures from the paper" table has a run on today's scene that shows why. Seeds 0-2 x 250 episodes, as
# maze_hypotheses. The control `defaults` is maze_main's settings: its seeds' 250 episodes should be the first
# 250 of maze_main's same seeds (a run trained on equals one stopped and resumed: test_train's resume test), so
# comparing the two episodes.csv files checks that on the maze.
#
# Bresa only, but for speed_0.1 (and its control), which changes how every action runs, for the baseline
# too. Left out: agent.task_action (maze_lock took it back on the defaults: its control is
# maze_executed) and env.ft_time_constant (kept in maze_paper too: not a learning setting).
study: maze_departures
description: "Issue 32 section 3: one departure of maze.yaml from the paper taken back at a time, against the defaults"
task: maze
episodes: 250
seeds: [0, 1, 2]
methods: [bresa, baseline]
control: defaults
settings:
  - name: defaults               # the control: maze.yaml as shipped (maze_main's settings)
    set: []
  - name: speed_0.1              # the reference speed before (the paper gives none), with its action time
    set: [env.speed=0.1, env.action_time=0.75]
  - name: minor_action_reference # a_hat from the reference, the paper's
    set: [env.minor_action=reference]
    methods: [bresa]
  - name: risk_target_task       # Q_risk's target at pi_task(s'), the paper's (Recovery RL's code)
    set: [agent.risk_target=task]
    methods: [bresa]
  - name: risk_loss_mse          # Q_risk's squared error, the paper's (Recovery RL's)
    set: [agent.risk_loss=mse]
    methods: [bresa]
  - name: segment_every_0        # Q_risk's tuples at the decisions only, the paper's (no segment, so no
    set: [agent.segment_every=0, agent.segment_target=policy]   # segment target either)
    methods: [bresa]
  - name: segment_target_policy  # a segment bootstraps from a new decision (the value before the departure)
    set: [agent.segment_target=policy]
    methods: [bresa]
