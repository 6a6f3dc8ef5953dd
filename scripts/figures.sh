#!/usr/bin/env bash
# Regenerate every figure the README shows, from bags this script records:
#   docs/figures/fig5_6, fig7 (PNG and SVG) and fig8a (PNG): `ac_experiment run paper`;
#   docs/figures/crane.gif: the ADCBC run of Sec. 5.2 drawn by `ac_animate`.
# Usage: scripts/figures.sh [OUT]   bags, report and logs go to OUT/paper (default bags)
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-bags}
scripts/setup.sh
export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}
.venv/bin/ac_experiment run paper --out "$out" --overwrite
mkdir -p docs/figures
for name in fig5_6 fig7 fig8a; do
  for ext in png svg; do
    if [ -f "$out/paper/$name.$ext" ]; then cp "$out/paper/$name.$ext" docs/figures/; fi
  done
done
# 60 s of simulated time in 10 s of GIF (6 simulated seconds per second of video), 10 fps.
.venv/bin/ac_animate "$out/paper/fig7_8__adcbc" -o docs/figures/crane.gif --speed 6 --fps 10
echo "figures in docs/figures"
