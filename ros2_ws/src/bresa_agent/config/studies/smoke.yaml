# A minute-sized study that runs every part of the pipeline: 2 settings (sigma 0.02 and 0.08) x 2 methods
# x 2 seeds x 3 navigation episodes, small networks and offline data (as the tests' SMALL), and a
# 5-episode model test of Bresa's best seed. Not a result: a check that studies, reports and Ray work.
study: smoke
description: "smoke test of the study pipeline (not a result)"
task: nav
episodes: 3
seeds: 2
methods: [bresa, baseline]
set: [offline.n_tuples=600, agent.pretrain_steps=20, agent.batch_size=32, "agent.hidden=[32, 32]",
      agent.learning_starts=16, agent.buffer_size=20000, env.horizon=30]
sweep: {key: env.sigma, values: [0.02, 0.08]}
model_test: {episodes: 5, methods: [bresa], test_seed: 10000}
