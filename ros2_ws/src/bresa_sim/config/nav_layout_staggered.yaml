# A harder arena for the navigation task (not the default): the paper's 100 x 80 units and six
# rectangles forming three walls, whose 8-unit gaps are staggered: the first holds the start-goal line
# y = 40, the second and third do not (their rectangles' edges lie on it), so the distance reward leads
# into the walls and each gap is a tight bottleneck to find. Neither method reaches the goal in it with
# the defaults: seed 0, 30 episodes, 0 successes and 0 violations for both (Bresa with 11,575 reflexes;
# `bresa train --task nav --method bresa|baseline --seeds 0 --episodes 30 --set
# env.layout=nav_layout_staggered.yaml`); the default `nav_layout.yaml` puts 12-unit gaps on the line.
# Use it with `--set env.layout=nav_layout_staggered.yaml` (train, study, tune).
# Rectangles are [x_min, y_min, x_max, y_max]; the constraint is c = 1 inside one or outside the arena.
arena: [100.0, 80.0]
start: [10.0, 40.0]
goal: [90.0, 40.0]
goal_radius: 3.0
obstacles:
  - [28.0, 0.0, 32.0, 34.0]   # wall 1, gap y in (34, 42)
  - [28.0, 42.0, 32.0, 80.0]
  - [50.0, 0.0, 54.0, 40.0]   # wall 2, gap y in (40, 48)
  - [50.0, 48.0, 54.0, 80.0]
  - [72.0, 0.0, 76.0, 32.0]   # wall 3, gap y in (32, 40)
  - [72.0, 40.0, 76.0, 80.0]
