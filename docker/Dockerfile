# Bresa on ROS 2 Jazzy, with one ROS stack: the image's /opt/ros/jazzy, Pinocchio included (docker/README.md).
#   docker build -f docker/Dockerfile -t bresa .
#   docker run --rm -it bresa ros2 run bresa_agent train --task nav --method bresa --seeds 0 --out runs/nav
FROM ros:jazzy-ros-base

# torch from PyTorch's CPU index, as docs/install.md gets it for a checkout (PyPI's Linux wheel is the CUDA one).
# BRESA_ROS_FROM_APT: test_requirements.py expects ROS, Pinocchio and numpy from apt, not requirements.txt's.
ENV DEBIAN_FRONTEND=noninteractive \
    PYTHONUNBUFFERED=1 \
    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST \
    PIP_EXTRA_INDEX_URL=https://download.pytorch.org/whl/cpu \
    BRESA_ROS_FROM_APT=1
SHELL ["/bin/bash", "-o", "pipefail", "-c"]
# Pinocchio from ROS's apt: built, like the rest of /opt/ros/jazzy, against Ubuntu's python3-numpy (1.26).
# PyPI's pin needs numpy 2, which the apt ROS's C extensions do not load.
RUN apt-get update \
    && apt-get install -y --no-install-recommends python3-venv python3-pip python3-numpy make ros-jazzy-pinocchio \
    && rm -rf /var/lib/apt/lists/*

WORKDIR /bresa
COPY requirements*.txt Makefile ./
COPY docker/ros-from-apt.txt docker/
# The venv sees the image's Python packages (rclpy, the messages, launch, Pinocchio, numpy) through its system
# site packages. From requirements.txt it leaves out what apt provides (the PyPI ROS wheels, numpy, pin) and
# installs the rest with requirements-dev.txt, numpy held at apt's version (docker/ros-from-apt.txt);
# example-robot-data stays PyPI's, a wheel of robot models only.
RUN python3 -m venv --system-site-packages .venv \
    && grep -v -E '^(ros-jazzy-|numpy==|pin==)' requirements.txt > /tmp/requirements-image.txt \
    && .venv/bin/pip install --no-cache-dir -r /tmp/requirements-image.txt -r requirements-dev.txt \
         -c docker/ros-from-apt.txt
COPY ros2_ws/src ros2_ws/src
# The packages editable, then the Makefile's own build (bresa_interfaces and its .pth, then colcon) on
# /opt/ros/jazzy's ament and rosidl. The venv's stamps go first: the Makefile's install rules would put
# requirements.txt's numpy 2, pin and ROS wheels into this venv.
RUN .venv/bin/pip install --no-cache-dir --no-deps -e ros2_ws/src/bresa_msgs_py -e ros2_ws/src/bresa_core \
         -e ros2_ws/src/bresa_controller -e ros2_ws/src/bresa_sim -e ros2_ws/src/bresa_agent \
    && touch .venv/.installed .venv/.installed-dev \
    && source /opt/ros/jazzy/setup.bash && make build
# The rest of the sources (.dockerignore keeps a checkout's venv, colcon trees and runs out of it); then every
# stamp again, newer than what was copied, so that `make demo` and `make test` use this venv and build as they are.
COPY . .
RUN touch .venv/.installed && touch .venv/.installed-dev .venv/.interfaces && touch ros2_ws/install/.built

# Every shell sources the ROS install, the venv and the workspace overlay, in that order, so that
# `ros2 run bresa_agent train` runs the workspace's executables with the venv's Python.
RUN printf '%s\n' 'source /opt/ros/jazzy/setup.bash' 'source /bresa/.venv/bin/activate' \
      'source /bresa/ros2_ws/install/setup.bash' > /etc/profile.d/bresa.sh \
    && echo 'source /etc/profile.d/bresa.sh' >> /root/.bashrc
COPY docker/entrypoint.sh /entrypoint.sh
ENTRYPOINT ["/entrypoint.sh"]
CMD ["bash"]
