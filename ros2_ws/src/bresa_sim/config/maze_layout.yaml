# The maze of the contact-rich exploration task (Sec. IV-A.2): a 50 mm channel with four turns and
# 70.35 cm along its centerline, three movable spheres inside, on a base plate in front of the Panda.
# The walls are derived from the centerline (offset on both sides, with end caps); edit the points to
# make another maze. World frame: the robot base at the origin, x forward, z up; metres.
origin: [0.40, -0.10]          # world (x, y) of the first centerline point
centerline:                    # points relative to origin; 0.2 + 0.1 + 0.2 + 0.1 + 0.1035 = 0.7035 m
  - [0.0, 0.0]
  - [0.2, 0.0]
  - [0.2, 0.1]
  - [0.0, 0.1]
  - [0.0, 0.2]
  - [0.1035, 0.2]
channel_width: 0.05            # Sec. IV-A.2: 50 mm
wall_thickness: 0.025          # walls of neighbouring legs meet: 2 x 25 mm fill the 100 mm pitch
wall_height: 0.04              # the peg tip runs 10 mm above the floor, 30 mm below the wall top
floor_z: 0.10                  # world z of the maze floor (top of the base plate)
tip_height: 0.01               # peg tip above the floor
start: 0.0                     # arc length of the start along the centerline (m)
goal_radius: 0.02              # success: the peg tip within this of the last centerline point
spheres:
  radius: 0.008                # 16 mm: the 30 mm peg passes one with 4 mm to spare, or pushes it
  mass: 0.02
  arc: [0.22, 0.5, 0.78]       # default positions, as fractions of the centerline length
offline_areas: [0.1, 0.3, 0.5, 0.7, 0.9]   # Sec. IV-B.2a: five areas (fractions of the length)
offline_area_length: 0.06      # each area spans this much centerline (m)
