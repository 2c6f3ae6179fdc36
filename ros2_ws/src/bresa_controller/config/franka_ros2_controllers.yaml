# The effort controller that Bresa's torques go to, for franka_ros2 (franka_bringup).
#
# Add these entries to franka_bringup/config/controllers.yaml (or pass a copy of that file with them as
# `controllers_yaml:=` to franka.launch.py), then on the robot PC:
#
#   ros2 launch franka_bringup franka.launch.py robot_type:=fr3 robot_ip:=<the robot's IP>
#   ros2 run controller_manager spawner joint_group_effort_controller
#   ros2 run bresa_controller torque_guard --ros-args -p thread_priority:=80   # beside the driver, always
#
# franka.launch.py starts the controller manager at update_rate 1000, joint_state_broadcaster on
# /franka/joint_states and franka_robot_state_broadcaster (the external wrench); it starts no effort
# controller. JointGroupEffortController (effort_controllers, a forward_command_controller) reads
# /joint_group_effort_controller/commands (std_msgs/Float64MultiArray, 7 values in `joints` order) and writes
# the last command to the joints every cycle, with no timeout: the torque guard between it and Bresa's
# controller commands zero when the commands stop (bresa_controller.torque_guard_node). libfranka adds
# gravity compensation to the commanded torques, as the sim node does.
# The `joints` are franka_ros2's names for an FR3 (<arm_id>_joint<i>); the only parameter this controller
# requires (ros2_controllers effort_controllers/doc/userdoc.rst).
/**:
  controller_manager:
    ros__parameters:
      joint_group_effort_controller:
        type: effort_controllers/JointGroupEffortController

/**:
  joint_group_effort_controller:
    ros__parameters:
      joints: [fr3_joint1, fr3_joint2, fr3_joint3, fr3_joint4, fr3_joint5, fr3_joint6, fr3_joint7]
