# The controller node against the MuJoCo maze sim (the defaults of the node; Sec. IV-B.2).
#   ros2 run bresa_controller controller --ros-args --params-file controller.yaml
/bresa_controller:
  ros__parameters:
    eps_safe: 0.45             # Sec. IV-B.2b
    reflex: true               # Bresa: Q_risk on every tick; false for the baseline (the agent checks decisions)
    critic_path: ""            # TorchScript Q_risk (bresa_agent.learning.critic_export); else the agent publishes /bresa/critic
    critic_wait: 2.0           # s: an action that comes before the first critic waits this long for it, then is rejected
    dry_run: false             # true: torques on /bresa/controller/effort_dry_run, zero commanded
    joint_names: [panda_joint1, panda_joint2, panda_joint3, panda_joint4, panda_joint5, panda_joint6, panda_joint7]
    max_state_age: 0.01        # s: an older joint state gets zero task torque; 0: no check (lockstep sim)
    max_state_gap: 0.5         # s: joint states stamped this far apart, or backwards (the sim restarted): actions end, re-hold; 0: no check
    max_wrench_age: 0.0        # s of joint states without an F/T wrench: the action ends, the pose holds; 0: no check
                               # (the sim publishes both together; on the robot, franka.yaml: 0.05)
    wrench_best_effort: false  # subscribe to the F/T topic best-effort (a driver publishing the sensor-data QoS)
    world_frames: [world, panda_link0, fr3_link0]  # wrench frame_ids in world axes; any other: the sensor's, rotated
    thread_priority: 0         # SCHED_FIFO priority (1-99) of the ticks' thread; 0: the default scheduler
    force_limit: 30.0          # N: the constraint c (Sec. IV-B.2)
    a_max: 0.03                # m: |dp_x|, |dp_y| of an action
    stiffness_min: 300.0       # N/m: K1, K2 range
    stiffness_max: 1000.0
    kz: 750.0                  # N/m (Sec. IV-B.2)
    kr: [100.0, 100.0, 0.0]    # Nm/rad (Sec. IV-B.2)
    speed: 0.05                # m/s of the linear reference: the training default (bresa_agent maze.yaml)
    tolerance: 0.002           # m: an action ends this close to its target ...
    action_time: 1.5           # s: ... or after this long (the training default)
    minor_action_size: 0.002   # m: the reference segment of a_hat
    minor_action: from_tip   # a_hat's dx, dy: from_tip (the training default) | reference (the paper's)
    nullspace_stiffness: 10.0  # Nm/rad toward the posture of the first joint state
    tip_z: 0.11                # m: the peg tip's height (maze floor 0.10 + 0.01)
    goal: [0.5035, 0.1, 0.02]  # x, y, radius of the goal region; radius 0: none
    # /bresa_controller/home (the agent's reset_service, for resets without a person): up, over, down
    home_start: [0.40, -0.10, 0.11]  # m: the peg tip at the maze's start
    home_clearance_z: 0.16     # m: tip height over the maze (the walls' top is at 0.14)
    home_speed: 0.05           # m/s
    home_stiffness: 1000.0     # N/m in x-y (z keeps kz)
    home_tolerance: 0.003      # m: each leg ends this close to its end
    home_force_limit: 30.0     # N: a contact stops the homing (it answers success: false, holding)
    home_timeout: 30.0         # s
    home_release_time: 1.0     # s at most, holding first for a contact to relax (after a violation)
    home_tare: false           # tare the F/T sensor at the start after each homing (the sim's reads tared)
    tare_samples: 100          # /bresa_controller/tare: the mean of this many readings, holding still, ...
    tare_max_spread: 2.0       # N: ... refused when the force varied more (moving, or in contact)
    topics:
      joint_states: /joint_states
      wrench: /ft_sensor/wrench
      effort_commands: /joint_group_effort_controller/commands
