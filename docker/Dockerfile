# nnref on the official ROS 2 Jazzy image: real ros2cli and rosbag2 with MCAP storage, with the
# project set up by the same scripts/setup.sh as everywhere else (it detects the sourced ROS,
# makes .venv with --system-site-packages and skips the PyPI ROS wheels: never both).
# Build from the repository root:  docker build -f docker/Dockerfile -t nnref .
# Default command: the demo (scripts/demo.sh). See docker/README.md and docker/compose.yaml.
FROM ros:jazzy

SHELL ["/bin/bash", "-o", "pipefail", "-c"]

# hadolint ignore=DL3008
RUN apt-get update \
    && apt-get install -y --no-install-recommends \
        python3-venv \
        python3-pip \
        ros-jazzy-rosbag2-storage-mcap \
    && rm -rf /var/lib/apt/lists/*

WORKDIR /nnref

# The repository (docker/Dockerfile.dockerignore keeps .venv, build outputs and bags out).
COPY . .

RUN source /opt/ros/jazzy/setup.bash \
    && scripts/setup.sh \
    && mkdir -p bags

ENV NNREF_ROOT=/nnref
ENTRYPOINT ["/nnref/docker/entrypoint.sh"]
CMD ["scripts/demo.sh"]
