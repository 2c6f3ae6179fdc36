# Fig. 6d / Sec. IV-C.3: the task discount gamma_task, gamma_safe = 0.65 for both methods,
# 24 seeds x 120 episodes. The paper's figure has no readable grid; the values here are ours: the ones
# the paper names (0.94 the baseline's, 0.95 Bresa's and the best found, 0.90 the maze's) and 0.92, 0.97.
study: nav_gamma_task
description: "Fig. 6d: success-violation ratio over gamma_task, gamma_safe = 0.65 (Sec. IV-C.3)"
task: nav
episodes: 120          # Sec. IV-C.3
seeds: 24              # Sec. IV-C.3
methods: [bresa, baseline]
set: [agent.gamma_safe=0.65]                             # Sec. IV-C.3: both methods
sweep: {key: agent.gamma_task, values: [0.90, 0.92, 0.94, 0.95, 0.97]}
