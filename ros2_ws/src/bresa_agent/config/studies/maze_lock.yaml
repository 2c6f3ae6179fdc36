# Issue 32: some seeds of the shipped defaults lock (maze_main's Bresa seeds 0 and 4: no success, a reflex on
# about 0.4 of the decisions from episode 25 on), while the others find the goal within 50 episodes.
# docs/maze_results.md, "Why some seeds lock", says what keeps them there (results/maze_lock_probe): SAC's
# critic overestimates a push into the start pocket's corner, bootstrapping through the violations it makes.
# This tests the cheapest remedy on the two seeds that lock, against maze_main's own runs of them (the
# control: the same config and seeds): a violation that costs the goal's bonus and ends the episode; and
# the remedy for the cause, SAC storing the action it chose instead of the shorter one the wall let through
# (agent.task_action=intended). The lock shows by episode 30 in the control, so 60 episodes answer it.
study: maze_lock
description: "Issue 32: do the locking seeds of the defaults still lock with a violation penalty and a terminal violation?"
task: maze
episodes: 60
seeds: [0, 4]
methods: [bresa]
set: []
settings:
  - name: penalty_terminal
    set: [env.violation_penalty=10.0, agent.terminal_on_violation=true]
  - name: intended
    set: [agent.task_action=intended]
