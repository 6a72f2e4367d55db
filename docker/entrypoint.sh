#!/usr/bin/env bash
# Container entry point: the sourced ROS 2 Jazzy, then nnref's environment, then the command.
set -eo pipefail
# shellcheck disable=SC1091
source /opt/ros/jazzy/setup.bash
# shellcheck source=scripts/env.sh
source /nnref/scripts/env.sh
exec "$@"
