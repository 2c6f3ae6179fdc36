# The controller node against a real Franka FR3 (franka_ros2) instead of the sim node (docs/franka_ros2.md).
#
#   # on the robot PC: franka_ros2 with the effort controller of franka_ros2_controllers.yaml (beside this file)
#   ros2 launch franka_bringup franka.launch.py robot_type:=fr3 robot_ip:=<the robot's IP>
#   ros2 run controller_manager spawner joint_group_effort_controller
#   ros2 run bresa_controller torque_guard --ros-args -p thread_priority:=80
#   # then, on the robot PC or another host
#   ros2 run bresa_controller controller --ros-args --params-file franka.yaml
#
# What franka.launch.py gives (bresa_sim.driver_profiles names the franka_ros2 source of each): joint states at
# the controller manager's 1 kHz on /franka/joint_states (the controller ticks once per message; /joint_states
# is joint_state_publisher's 30 Hz merge, stamped when it publishes: never tick on it), joints fr3_joint1..7, and
# franka_robot_state_broadcaster's estimated external wrench (O_F_ext_hat_K) on
# /franka_robot_state_broadcaster/external_wrench_in_base_frame, frame_id the URDF's root (base), best effort.
# A wrist F/T sensor instead: remap its WrenchStamped onto that topic (-r ...:=/your_ft_driver/wrench) and set
# wrench_best_effort to its driver's QoS; a frame_id not in world_frames is the sensor's, rotated to the base.
# The torques go to the torque guard (bresa_controller.torque_guard_node), which forwards them to
# /joint_group_effort_controller/commands and commands zero when they stop for 5 ms: JointGroupEffortController
# holds the last command for ever, so without the guard a dead or hung controller leaves its torque on the arm.
#
# Start with dry_run: true (the torques go to /bresa/controller/effort_dry_run, zero is commanded);
# check them, then set dry_run: false. The Franka adds gravity itself, as the sim node does.
# The agent checks at start-up that the env settings below (speed, action_time, minor_action, the bounds)
# are its run's: `train --transport ros` refuses a difference (train with --set env.speed=0.05 ...), and
# `evaluate --transport ros` tests in the controller's settings and names them in its JSON (graph_env).
/bresa_controller:
  ros__parameters:
    use_sim_time: false
    dry_run: true
    eps_safe: 0.45
    reflex: true
    critic_path: ""            # empty: the agent's (evaluate/train --transport ros export the run's Q_risk and send it on
                               # /bresa/critic); or a TorchScript file they wrote, e.g. runs/maze/bresa/critic.pt
    # the driver's joint names (franka_ros2 names them <arm_id>_joint<i>: fr3_joint1 ... fr3_joint7 for an FR3)
    joint_names: [fr3_joint1, fr3_joint2, fr3_joint3, fr3_joint4, fr3_joint5, fr3_joint6, fr3_joint7]
    max_state_age: 0.01        # joint states come at 1 kHz; older ones get zero task torque
    max_state_gap: 0.5         # s: joint states stamped this far apart (the driver restarted): actions end, re-hold at the new state
    max_wrench_age: 0.05       # no wrench for 50 ms of joint states (the broadcaster or sensor driver gone): the action
                               # ends, the pose holds, actions are rejected until it is back. Counted in messages, not
                               # by stamps; the broadcaster publishes at 1 kHz, a sensor slower than 20 Hz needs more
    wrench_best_effort: true   # franka_robot_state_broadcaster publishes QoS(1).best_effort(): a reliable subscription
                               # never matches it, and every action is rejected "no F/T wrench yet"
    world_frames: [base, world, fr3_link0, panda_link0]  # frame_ids read in world (base) axes: the broadcaster's
                               # base-frame wrench is in `base`; any other frame_id (its stiffness-frame topic's
                               # fr3_link8, a wrist sensor's) is the sensor's, rotated by the tip's orientation
    thread_priority: 50        # SCHED_FIFO for the ticks' thread (needs an rtprio limit, as the Franka setup asks)
    force_limit: 30.0
    a_max: 0.03
    stiffness_min: 300.0
    stiffness_max: 1000.0
    kz: 750.0
    kr: [100.0, 100.0, 0.0]
    speed: 0.05                # m/s: half the sim's default. In simulation a run trained at 0.1 m/s and tested at
                               # 0.05 had no violation in 200 runs where it had 94 at 0.1 (README, the maze results)
    tolerance: 0.002
    action_time: 1.5           # s: doubled with the halved speed, so that an action gets as far
    minor_action_size: 0.002
    minor_action: from_tip   # a_hat's dx, dy: from_tip (the training default) | reference (the paper's)
    nullspace_stiffness: 10.0
    tip_z: 0.11                # measure on your setup: the peg tip's z in the robot base frame
    goal: [0.0, 0.0, 0.0]      # the real maze's goal region [x, y, r] to end actions there; r = 0: none
    # /bresa_controller/home: up to home_clearance_z, over to above home_start, down. Measure both on your
    # setup (the base frame) before an agent's reset_service names it; try it alone first, in dry run
    home_start: [0.40, -0.10, 0.11]
    home_clearance_z: 0.16     # above the walls and whatever else stands on the table
    home_speed: 0.05
    home_stiffness: 1000.0
    home_tolerance: 0.003
    home_force_limit: 30.0     # a contact stops the homing and holds
    home_timeout: 30.0
    home_release_time: 1.0     # after a violation: first hold until the force is under half the limit
    # The sim's F/T reads the external wrench with the tool's weight removed (a tared sensor), and Q_risk
    # is trained on that: tare the real one at the start, the peg in free space (ros2 service call
    # /bresa_controller/tare std_srvs/srv/Trigger), or after every homing with home_tare
    home_tare: true
    tare_samples: 100          # 0.1 s of readings at 1 kHz
    tare_max_spread: 2.0       # N: a tare while moving or in contact is refused
    topics:
      joint_states: /franka/joint_states        # joint_state_broadcaster, 1 kHz (not /joint_states: 30 Hz)
      wrench: /franka_robot_state_broadcaster/external_wrench_in_base_frame
      effort_commands: /bresa/torque_guard/commands  # the torque guard's input; it forwards to the effort controller
