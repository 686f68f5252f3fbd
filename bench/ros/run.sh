#!/usr/bin/env bash
# ROS 2 node benchmark (see measure.py): the node and the Cyclone DDS peer inside a
# throw-away network namespace. Needs root, python3 with `cyclonedds`, and the release build:
#   cargo build --release -p twin_node && bench/ros/run.sh [--sim SECONDS]
set -euo pipefail
cd "$(dirname "$0")/../.."
twin=${TWIN_BIN:-${CARGO_TARGET_DIR:-target}/release/twin}
export CYCLONEDDS_URI='<CycloneDDS><Domain><General><Interfaces><NetworkInterface name="lo"/></Interfaces></General></Domain></CycloneDDS>'
exec scripts/netns.sh run "twin-bench-$$" python3 bench/ros/measure.py --twin "$twin" "$@"
