#!/bin/bash
# Regenerates the maneuver animations in docs/robots/ (robots/README.md "Maneuvers") with the
# built binary. Usage: scripts/robot_figures.sh [build-dir]
set -euo pipefail
cd "$(dirname "$0")/.."
rapid="${1:-build}/app/rapid"
out=docs/robots
mkdir -p "$out"
for s in upright c-rotate perch-hold perch-climb; do
  "$rapid" sim switchblade --scenario "$s" --animate "$out/switchblade-$s.html" >/dev/null
done
for s in stand moonwalk; do
  "$rapid" sim switchbot --scenario "$s" --animate "$out/switchbot-$s.html" >/dev/null
done
"$rapid" sim mip --backlash-deg 1 --animate "$out/mip-backlash-1deg.html" >/dev/null || true  # exit 4: limit cycle
echo "wrote $(ls "$out" | wc -l) animations to $out"
