# The agent node against the real arm (`ros2 run bresa_agent evaluate --transport ros ... --ros-args
# --params-file franka_agent.yaml`, or train): there is no sim node whose env settings to check
# (sim_node), and no /sim/reset (reset_service): before each episode the agent logs what to do and waits
# for the operator, who puts the peg at the start and calls
#   ros2 service call /bresa_agent/start std_srvs/srv/Trigger
# reset_service: /bresa_controller/home resets without a person: the controller lifts the peg out of the
# maze, moves it over the walls and lowers it at its home_start (franka.yaml), and answers when it is there
# (a contact on the way stops it, holding: the agent says why and waits for the operator's start, as above).
# Any other std_srvs/Trigger homing works too.
# The agent talks to the controller only (/bresa/action, /bresa/reflex, /bresa/action_result, /bresa/critic): the
# driver's topics (franka_ros2's /franka/joint_states, the broadcaster's wrench, the effort controller) are the
# controller's, in franka.yaml; docs/franka_ros2.md says what runs beside them on the robot.
/bresa_agent:
  ros__parameters:
    sim_node: ""
    reset_service: ""
