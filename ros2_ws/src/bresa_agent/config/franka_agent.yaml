# The agent node against the real arm (`ros2 run bresa_agent evaluate --transport ros ... --ros-args
# --params-file franka_agent.yaml`, or train): there is no sim node whose env settings to check
# (sim_node), and no /sim/reset (reset_service): before each episode the agent logs what to do and waits
# for the operator, who puts the peg at the start and calls
#   ros2 service call /bresa_agent/start std_srvs/srv/Trigger
# Give reset_service the name of your own homing service (a std_srvs/Trigger) to reset without a person.
/bresa_agent:
  ros__parameters:
    sim_node: ""
    reset_service: ""
