#!/usr/bin/env bash
# Set up (if needed), then run the paper's Sec. 5.2 scenario through the three nodes as
# separate processes, record it to bags/sec52/, and print the metrics (and plot.png).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}
exec .venv/bin/ac_run --overwrite "$@"
