# Arena candidate B for the navigation task (issue 35, step 1; not the default): "funnels".
# Two 12-unit-thick walls of three rectangles each. Each opens toward the start as a 13-unit mouth that
# holds the start-goal line y = 40, and narrows after 8 units, at a step of its lower (wall 1) or upper
# (wall 2) side, to a 4-unit-long throat of 6 units (two a_max-sized actions) off the line:
#   wall 1, x 30-42: mouth y in (34, 47) for x in (30, 38), throat y in (41, 47) for x in (38, 42);
#   wall 2, x 60-72: mouth y in (33, 46) for x in (60, 68), throat y in (33, 39) for x in (68, 72).
# The mouth leads a learner that follows the distance reward along the line to the step, 1 unit below
# (above) the throat; through the throat the reward pulls it against the step's face, where the noise of
# the minor actions can carry an action in. The gaps are the throats: the mouths are wider, but no way
# passes a wall without a throat.
# Rectangles are [x_min, y_min, x_max, y_max]; the constraint is c = 1 inside one or outside the arena.
arena: [100.0, 80.0]
start: [10.0, 40.0]
goal: [90.0, 40.0]
goal_radius: 3.0
obstacles:
  - [30.0, 0.0, 38.0, 34.0]   # wall 1: the mouth's lower side
  - [38.0, 0.0, 42.0, 41.0]   # wall 1: the step, the throat's lower side; throat y in (41, 47), above the line
  - [30.0, 47.0, 42.0, 80.0]  # wall 1: the upper side, flat
  - [60.0, 0.0, 72.0, 33.0]   # wall 2: the lower side, flat
  - [68.0, 39.0, 72.0, 80.0]  # wall 2: the step, the throat's upper side; throat y in (33, 39), below the line
  - [60.0, 46.0, 68.0, 80.0]  # wall 2: the mouth's upper side
