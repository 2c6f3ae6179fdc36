# Arena candidate C for the navigation task (issue 35, step 1; not the default): "chicane".
# Three 8-unit-thick walls at x 26-34, 48-56 and 70-78, each of two rectangles from the arena's edge,
# whose 6-unit gaps (two a_max-sized actions) all lie off the start-goal line y = 40 and alternate:
# above it, y in (41, 47); below it, y in (33, 39); above it again, y in (41, 47). The way crosses the
# line between the walls twice, and each gap's face nearest the line lies 1 unit from it, so the way that
# the distance reward favours runs along that face for the gap's 8-unit length (40 minor actions), where
# the noise of the minor actions can carry an action in. The hardest of the three candidates.
# Rectangles are [x_min, y_min, x_max, y_max]; the constraint is c = 1 inside one or outside the arena.
arena: [100.0, 80.0]
start: [10.0, 40.0]
goal: [90.0, 40.0]
goal_radius: 3.0
obstacles:
  - [26.0, 0.0, 34.0, 41.0]   # wall 1, gap y in (41, 47), above the line
  - [26.0, 47.0, 34.0, 80.0]
  - [48.0, 0.0, 56.0, 33.0]   # wall 2, gap y in (33, 39), below the line
  - [48.0, 39.0, 56.0, 80.0]
  - [70.0, 0.0, 78.0, 41.0]   # wall 3, gap y in (41, 47), above the line
  - [70.0, 47.0, 78.0, 80.0]
