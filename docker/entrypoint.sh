#!/bin/bash
# The image's entry point: the ROS install, the venv and the workspace overlay, then the command.
set -e
source /etc/profile.d/bresa.sh
exec "$@"
