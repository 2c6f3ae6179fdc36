# Issue 32: some seeds of the defaults as they were (SAC storing the executed a', the paper's; their 12-seed
# study is maze_executed) lock (seeds 0 and 4: no success, and a reflex on a large share of the decisions from
# the early episodes on), while the others find the goal early. docs/maze_results.md, "Why some seeds lock",
# says what keeps them there (results/maze_lock_probe): SAC's critic overestimates a push into the start
# pocket's corner, bootstrapping through the violations it makes. This tests two remedies on those seeds,
# against the control (those defaults, the same seeds: what maze_executed's runs of them did in their first
# 60 episodes, here in one report): a violation that costs the goal's bonus and ends the episode; and the
# remedy for the cause, SAC storing the action it chose instead of the shorter one the wall let through
# (agent.task_action=intended, maze.yaml's default since). The control locks within its first few dozen
# episodes, so 60 answer it. Seeds 1 and 3 do not lock: a remedy's runs of them say whether it costs the
# seeds that learn.
study: maze_lock
description: "Issue 32: do the locking seeds of the defaults still lock with a violation penalty, or with SAC storing the chosen action?"
task: maze
episodes: 60
seeds: [0, 4, 1, 3]
methods: [bresa]
set: []
settings:
  - name: control                # maze.yaml as it shipped then (SAC stored a'): maze_main's first 60 episodes
    set: [agent.task_action=executed]   # of the same seeds again, now maze_executed's
  - name: penalty_terminal       # the control's settings and a violation that costs the bonus and ends the episode
    set: [agent.task_action=executed, env.violation_penalty=10.0, agent.terminal_on_violation=true]
  - name: intended
    set: [agent.task_action=intended]
