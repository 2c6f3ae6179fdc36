# Bresa on ROS 2 Jazzy, with one ROS stack: the image's /opt/ros/jazzy (docker/README.md says why).
#   docker build -f docker/Dockerfile -t bresa .
#   docker run --rm -it bresa ros2 run bresa_agent train --task nav --method bresa --seeds 0 --out runs/nav
FROM ros:jazzy-ros-base

ENV DEBIAN_FRONTEND=noninteractive \
    PYTHONUNBUFFERED=1 \
    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
SHELL ["/bin/bash", "-o", "pipefail", "-c"]
RUN apt-get update \
    && apt-get install -y --no-install-recommends python3-venv python3-pip python3-numpy make \
    && rm -rf /var/lib/apt/lists/*

WORKDIR /bresa
COPY requirements*.txt Makefile ./
COPY docker/ros-from-apt.txt docker/
# The venv sees the image's ROS Python packages (rclpy, the messages, launch) through its system site
# packages; requirements.txt's PyPI ROS wheels are left out, and numpy is held at the version the
# image's ROS message modules were built against.
RUN python3 -m venv --system-site-packages .venv \
    && grep -v -E '^ros-jazzy-' requirements.txt > /tmp/requirements-image.txt \
    && .venv/bin/pip install --no-cache-dir -r /tmp/requirements-image.txt -c docker/ros-from-apt.txt \
    && if [ -f requirements-dev.txt ]; then .venv/bin/pip install --no-cache-dir -r requirements-dev.txt \
         -c docker/ros-from-apt.txt; fi
COPY ros2_ws/src ros2_ws/src
RUN source /opt/ros/jazzy/setup.bash && source .venv/bin/activate \
    && pip install --no-cache-dir --no-deps -e ros2_ws/src/bresa_msgs_py -e ros2_ws/src/bresa_core \
         -e ros2_ws/src/bresa_controller -e ros2_ws/src/bresa_sim -e ros2_ws/src/bresa_agent \
    && colcon build --base-paths ros2_ws/src --build-base ros2_ws/build --install-base ros2_ws/install \
         --log-base ros2_ws/log --event-handlers console_cohesion- \
    && touch .venv/.installed .venv/.interfaces ros2_ws/install/.built
# (The Makefile's stamps: `make demo` and `make test` in the image use this venv and build as they are.)
# The rest of the sources (.dockerignore keeps a checkout's venv, colcon trees and runs out of it).
COPY . .

# Every shell sources the ROS install, the venv and the workspace overlay, in that order, so that
# `ros2 run bresa_agent train` runs the workspace's executables with the venv's Python.
RUN printf '%s\n' 'source /opt/ros/jazzy/setup.bash' 'source /bresa/.venv/bin/activate' \
      'source /bresa/ros2_ws/install/setup.bash' > /etc/profile.d/bresa.sh \
    && echo 'source /etc/profile.d/bresa.sh' >> /root/.bashrc
COPY docker/entrypoint.sh /entrypoint.sh
ENTRYPOINT ["/entrypoint.sh"]
CMD ["bash"]
