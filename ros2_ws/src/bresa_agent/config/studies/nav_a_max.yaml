# Fig. 6a / Sec. IV-C.1: action size a_max in {1, 2, 3, 4} (the paper finds 3 best).
# The paper states neither seeds nor episodes for this study: 12 seeds x 120 episodes as in Sec. IV-B.1b.
study: nav_a_max
description: "Fig. 6a: success-violation ratio over the action size a_max (Sec. IV-C.1)"
task: nav
episodes: 120
seeds: 12
methods: [bresa, baseline]
set: []
sweep: {key: env.a_max, values: [1.0, 2.0, 3.0, 4.0]}   # Sec. IV-C.1
