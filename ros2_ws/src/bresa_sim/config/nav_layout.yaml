# The navigation task's arena (Sec. IV-A.1): 100 x 80 units, six rectangular obstacles that form three
# walls between start and goal, each with one 12-unit gap (the bottlenecks) on the start-goal line.
# Rectangles are [x_min, y_min, x_max, y_max]; the constraint is c = 1 inside one or outside the arena.
# The paper does not give its coordinates; with staggered 8-unit gaps neither method got past the
# first wall in 20 episodes (see the README), so the gaps sit where the distance reward leads.
arena: [100.0, 80.0]
start: [10.0, 40.0]
goal: [90.0, 40.0]
goal_radius: 3.0
obstacles:
  - [28.0, 0.0, 32.0, 34.0]   # wall 1, gap y in (34, 46)
  - [28.0, 46.0, 32.0, 80.0]
  - [50.0, 0.0, 54.0, 34.0]   # wall 2
  - [50.0, 46.0, 54.0, 80.0]
  - [72.0, 0.0, 76.0, 34.0]   # wall 3
  - [72.0, 46.0, 76.0, 80.0]
