#!/usr/bin/env bash
# Sets up a fresh Debian machine, builds rapid and runs the main job on the built-in defaults.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh
scripts/build.sh
mkdir -p out
exec build/app/rapid identify fixtures/trials/amax22-sim-01.csv --rig fixtures/rig/rapid-rig.json
