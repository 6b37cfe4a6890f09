#!/usr/bin/env bash
# make test-ros2: the package as a ROS user builds, launches and tests it. The ROS 2 command line,
# launch and launch_testing (no PyPI wheels) are built once from ../shared/ros2-cli into .ros2ws on
# top of .venv-colcon (the pinned requirements); this package is built there with colcon, and
# `colcon test` runs what only a colcon workspace can: the launch_testing tests of test/launch/ and
# the command line of test/ros2cli/ (the rest of the suite ran in make test-main).
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=.venv-colcon
WS=.ros2ws
CLI=../shared/ros2-cli
if [ ! -x "$CLI/build.sh" ]; then
  echo "test-ros2: skipped: $CLI/build.sh is absent (ros2, launch and launch_testing have no wheels; CI has them)"
  exit 0
fi
# a child of another ROS environment must not inherit its loader path or the wheels' bootstrap guard
unset LD_LIBRARY_PATH _ROS_WHEELS_BOOTSTRAP_COMPLETE AMENT_PREFIX_PATH CMAKE_PREFIX_PATH COLCON_PREFIX_PATH
if [ ! -f "$WS/.built" ]; then
  "$CLI/build.sh" "$VENV" "$WS"
  touch "$WS/.built"
fi
colcon() { "$VENV/bin/colcon" "$@"; }
set +u
# shellcheck disable=SC1091
source "$WS/install/setup.bash"
set -u
colcon build --base-paths . --packages-select windrow_centerline --build-base "$WS/build" \
    --install-base "$WS/install" --event-handlers console_cohesion- summary- >"$WS/package_build.log" 2>&1 \
  || { tail -30 "$WS/package_build.log" >&2; exit 1; }
set +u
# shellcheck disable=SC1091
source "$WS/install/setup.bash"
set -u
started=$(date +%s)
status=0
colcon test --base-paths . --packages-select windrow_centerline --build-base "$WS/build" \
    --install-base "$WS/install" --test-result-base "$WS/test_results" --event-handlers console_direct+ \
    --pytest-args test/launch test/ros2cli || status=$?
colcon test-result --test-result-base "$WS/test_results" --all --verbose || status=$?
echo "colcon test: $(( $(date +%s) - started )) s"
exit "$status"
