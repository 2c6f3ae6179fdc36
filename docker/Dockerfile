# Bresa on ROS 2 Jazzy. The steps are the Makefile's: a venv with the pinned requirements, the
# packages installed editable, then `colcon build` of ros2_ws.
#   docker build -f docker/Dockerfile -t bresa .
#   docker run --rm -it bresa make demo        (or: bash -lc "ros2 run bresa_agent train --help")
FROM ros:jazzy-ros-base

ENV DEBIAN_FRONTEND=noninteractive \
    PYTHONUNBUFFERED=1 \
    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
RUN apt-get update && apt-get install -y --no-install-recommends python3-venv python3-pip make \
    && rm -rf /var/lib/apt/lists/*

WORKDIR /bresa
COPY requirements.txt Makefile ./
COPY ros2_ws/src ros2_ws/src
# `make install` = venv + pinned requirements + editable packages (as on a fresh machine).
# The image's python is 3.12. Every compiled pin of requirements.txt has a cp312 manylinux wheel
# (ros-rclpy, ros-rmw-fastrtps-cpp, pin, numpy, numba, llvmlite, scipy, ray: checked with `pip download --python-version 3.12
# --only-binary=:all:`), and the ros-jazzy-* wheels pin the same Jazzy rclpy the image has, so the venv
# is self-contained either way. On PyPI, torch==2.13.0 for Linux is the CUDA build (a few GB).
RUN make install
# `make build` = colcon build of the workspace, in the venv, over the image's /opt/ros/jazzy.
RUN bash -c "source /opt/ros/jazzy/setup.bash && make build"
# The rest of the sources (.dockerignore keeps a checkout's venv, colcon trees and runs out of the context).
COPY . .

# Every bash shell, login (`bash -lc "ros2 run bresa_agent train ..."`, the RUNs below) or interactive,
# sources the ROS install and the workspace overlay, so `ros2 run bresa_agent train` works, then puts
# the venv's packages first: the setup scripts put /opt/ros/jazzy's Python modules ahead of the venv,
# and their message modules' C extensions are built against Ubuntu's numpy 1.x, which the venv's
# numpy 2 does not load. The venv holds rclpy and the messages too (the ros-jazzy-* wheels), as the
# Makefile's runs use them; /opt/ros/jazzy still gives the ros2 CLI and launch. (Ubuntu's .bashrc returns
# early in a non-interactive shell, so the login shells read it from /etc/profile.d.)
RUN printf '%s\n' 'if [ -n "$BASH_VERSION" ]; then' \
      '  source /opt/ros/jazzy/setup.bash && source /bresa/.venv/bin/activate && source /bresa/ros2_ws/install/setup.bash' \
      '  export PYTHONPATH=/bresa/.venv/lib/python3.12/site-packages:$PYTHONPATH' 'fi' > /etc/profile.d/bresa.sh \
    && echo 'source /etc/profile.d/bresa.sh' >> /root/.bashrc
SHELL ["/bin/bash", "-lc"]
CMD ["bash"]
