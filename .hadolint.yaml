# hadolint (make lint) on docker/Dockerfile.
ignored:
  # apt packages unpinned: the base image ros:jazzy-ros-base moves with Ubuntu's and ROS's point
  # releases, whose repositories keep only the current versions; a pin would break the build.
  - DL3008
