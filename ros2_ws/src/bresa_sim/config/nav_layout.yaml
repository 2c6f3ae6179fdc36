# The navigation task's arena (Sec. IV-A.1): 100 x 80 units, six rectangular obstacles that form three
# walls, each with one tight gap (the bottlenecks), at staggered heights between start and goal.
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
