# Fig. 6b / Sec. IV-C.2: action noise sigma in {0.02, 0.04, 0.08}, 20 seeds (episodes: 120, Sec. IV-B.1b).
# Paper: Bresa improves the success-violation ratio over the baseline by 292%, 750% and 656%.
study: nav_sigma
description: "Fig. 6b: success-violation ratio over the action noise sigma (Sec. IV-C.2)"
task: nav
episodes: 120
seeds: 20              # Sec. IV-C.2: "in average over 20 seeds"
methods: [bresa, baseline]
set: []
sweep: {key: env.sigma, values: [0.02, 0.04, 0.08]}     # Sec. IV-C.2
