# Fig. 5b, Fig. 8 / Sec. IV-B.2c and Table I: the contact-rich maze, 12 seeds x 500 episodes, both methods
# (gamma_safe 0.675, gamma_task 0.90, eps_safe 0.45: config/maze.yaml), then the model test of Bresa's
# best seed: 200 runs without learning (Sec. IV-D). Paper: Bresa 81.6 / 165.6, baseline 10.5 / 271.1;
# model test 196 successes, 2 violations of 200.
study: maze_main
description: "Fig. 5b, Fig. 8 and Table I: Bresa vs the baseline on the maze (Sec. IV-B.2, IV-D)"
task: maze
episodes: 500          # Sec. IV-B.2b
seeds: 12              # Sec. IV-B.2b
methods: [bresa, baseline]
set: []
settings:
  - name: default
    set: []
model_test: {episodes: 200, methods: [bresa], test_seed: 10000}   # Sec. IV-D, Table I
# Table I's real-world rows in simulation: the model test again with random pushes on the peg (env.push_force
# N, at the env's push_rate 0.5/s, each push_duration 0.2 s), successes / violations / reflexes per force
perturbation_test: {forces: [5, 10, 20], episodes: 200}
