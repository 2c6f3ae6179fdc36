# Fig. 6c / Sec. IV-C.3: the safety-critic discount gamma_safe, gamma_task = 0.94 for both methods,
# 24 seeds x 120 episodes. The paper's figure has no readable grid; the values here are ours: the ones
# the paper names (0.65 Bresa's, 0.75 the best found, 0.80 the baseline's) bracketed by 0.55 and 0.85.
study: nav_gamma_safe
description: "Fig. 6c: success-violation ratio over gamma_safe, gamma_task = 0.94 (Sec. IV-C.3)"
task: nav
episodes: 120          # Sec. IV-C.3
seeds: 24              # Sec. IV-C.3
methods: [bresa, baseline]
set: [agent.gamma_task=0.94]                             # Sec. IV-C.3: both methods
sweep: {key: agent.gamma_safe, values: [0.55, 0.65, 0.75, 0.80, 0.85]}
