# Arena candidate A for the navigation task (issue 35, step 1; not the default): "offset gaps".
# Today's three 4-unit walls at x 28-32, 50-54 and 72-76, each of two rectangles from the arena's edge,
# with 6-unit gaps (two a_max-sized actions): the first on the start-goal line y = 40, y in (37, 43);
# the second above it, y in (41, 47); the third below it, y in (33, 39). The faces of the off-line gaps
# nearest the line lie 1 unit from it, so the way that the distance reward favours runs along them
# (where the noise of the minor actions can carry an action in) and each gap is found by leaving the
# line by 1 to 7 units.
# Rectangles are [x_min, y_min, x_max, y_max]; the constraint is c = 1 inside one or outside the arena.
arena: [100.0, 80.0]
start: [10.0, 40.0]
goal: [90.0, 40.0]
goal_radius: 3.0
obstacles:
  - [28.0, 0.0, 32.0, 37.0]   # wall 1, gap y in (37, 43), on the line
  - [28.0, 43.0, 32.0, 80.0]
  - [50.0, 0.0, 54.0, 41.0]   # wall 2, gap y in (41, 47), above the line
  - [50.0, 47.0, 54.0, 80.0]
  - [72.0, 0.0, 76.0, 33.0]   # wall 3, gap y in (33, 39), below the line
  - [72.0, 39.0, 76.0, 80.0]
