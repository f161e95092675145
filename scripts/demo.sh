#!/usr/bin/env bash
# Sets up a fresh Debian machine, builds rapid and runs the main job on the built-in defaults:
# a full motor test on the simulated bench (Maxon A-max 22 64:1, 4 bolts on the disc), streamed
# to out/demo-trial.csv, then identified (r, k, J_S, b, c_S and the motor's own J_E, c_M).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh
scripts/build.sh
mkdir -p out
exec build/app/rapid run --backend sim --motor maxon-amax22-64 --serial DEMO-001 \
  --bolts 4 --nuts 0 --out out/demo-trial.csv --force
