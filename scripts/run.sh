#!/usr/bin/env bash
# Set up (if needed) and start the plant with its default configuration,
# recording to runs/*.mcap in the current folder.  Extra arguments go to the node, e.g.
#   scripts/run.sh -p real_time_factor:=0.0
# (equivalent of: ros2 run fracdamp_ros shaft_node --ros-args --params-file config/shaft.yaml)
set -eo pipefail
ROOT="$(cd "$(dirname "$(readlink -f "${BASH_SOURCE[0]}")")/.." && pwd)"
. "$ROOT/scripts/setup.sh"
SHARE="$ROOT/install/fracdamp_ros/share/fracdamp_ros"
exec "$ROOT/install/fracdamp_ros/lib/fracdamp_ros/shaft_node" --ros-args \
  --params-file "$SHARE/config/shaft.yaml" "$@"
