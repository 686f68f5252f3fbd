#!/usr/bin/env bash
# The whole test suite: every crate's unit, integration and doc tests (physics compiled
# optimised, see [profile.test] in Cargo.toml), then one summary line over all test binaries.
set -uo pipefail
cd "$(dirname "$0")/.."
scripts/install-test-deps.sh
# The cross-crate tests drive the real `twin` binaries; `cargo test` builds them with the
# optimised test profile, so point the tests there instead of a second (release) build.
target="${CARGO_TARGET_DIR:-target}"
case "$target" in /*) ;; *) target="$PWD/$target" ;; esac
export TWIN_BIN="${TWIN_BIN:-$target/debug/twin}"
export ROS2_PYTHON="${ROS2_PYTHON:-${ROS2_VENV:-${XDG_CACHE_HOME:-$HOME/.cache}/harvester-twin/ros2-venv}/bin/python}"
export PLC_CONTROLLER_BIN="${PLC_CONTROLLER_BIN:-$target/debug/plc_controller}"
log=$(mktemp)
trap 'rm -f "$log"' EXIT
cargo test --workspace --locked --no-fail-fast "$@" 2>&1 | tee "$log"
status=${PIPESTATUS[0]}
passed=$(grep -Eo 'test result: [A-Za-z]+\. [0-9]+ passed' "$log" | awk '{s+=$4} END {print s+0}')
failed=$(grep -Eo '[0-9]+ failed' "$log" | awk '{s+=$1} END {print s+0}')
echo
echo "harvester-twin: ${passed} passed, ${failed} failed"
exit "$status"
