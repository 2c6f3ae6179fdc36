"""Algorithm 1's fast loop and what it runs on, for the simulation and the controller node alike (pure Python,
no rclpy): the control loop and the reflex, the robot model and its inverse kinematics, the Cartesian
impedance law and the trajectory controller, Q_risk's batch-1 MLP and the critic file's format."""
