#!/usr/bin/env bash
# Set up (if needed), then run the paper's experiments (Figs. 5-9) through the node graph,
# every run as separate processes with the recorder; bags, metrics, report and figures in bags/paper/.
# A rerun replaces what the last one wrote there (--overwrite); other files in bags/paper/ stay.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}
exec .venv/bin/ac_experiment run paper --overwrite "$@"
