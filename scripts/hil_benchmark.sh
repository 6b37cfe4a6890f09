#!/usr/bin/env bash
# Hardware-in-the-loop benchmark: the node in its own process, the sample slice replayed through
# it at 1x and faster; prints per-rate drops and p99 latency and the highest rate with no drops,
# the node's CPU share split by what uses it, its callback over the core on the same clouds, and
# the floor: a node that only takes the clouds, on the same replay.
# Usage: scripts/hil_benchmark.sh [BAG] [RATES]   (defaults: the demo's sample slice, 1,2,3,4,5,6,8)
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=${VENV:-.venv}
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-91}
export FASTRTPS_DEFAULT_PROFILES_FILE=${FASTRTPS_DEFAULT_PROFILES_FILE:-$PWD/config/fastdds_large_clouds.xml}
BAG=${1:-out/sample_curve_4s_seed7}
RATES=${2:-1,2,3,4,5,6,8}
if [ ! -d "$BAG" ]; then
  "$VENV/bin/windrow_centerline_make_slice" "$BAG" --scenario curve --seconds 4 --seed 7
fi
mkdir -p out
"$VENV/bin/windrow_centerline_node" --ros-args -p urdf_file:="$PWD/config/vario700_sensorrig.urdf" > out/hil_node.log 2>&1 &
NODE=$!
trap 'kill -INT $NODE 2>/dev/null || true; wait $NODE 2>/dev/null || true' EXIT
sleep 2
"$VENV/bin/windrow_centerline_replay" "$BAG" --hil --no-progress --json out/hil_1x.json --csv out/hil_1x.csv
"$VENV/bin/windrow_centerline_replay" "$BAG" --rates "$RATES" --no-progress --json out/hil_rates.json
kill -INT $NODE 2>/dev/null || true; wait $NODE 2>/dev/null || true
"$VENV/bin/python" -m windrow_centerline.cli.listen_floor &
FLOOR=$!
sleep 2
"$VENV/bin/windrow_centerline_replay" "$BAG" --no-progress > /dev/null
wait $FLOOR
