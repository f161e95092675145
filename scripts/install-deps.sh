#!/usr/bin/env bash
# Installs every Debian package rapid needs to build, test and render the rig.
# Idempotent; needs root (or sudo). Debian 12 (bookworm) or newer.
set -euo pipefail
packages=(
  build-essential cmake ninja-build pkg-config git
  libeigen3-dev            # ident/, robots/: linear algebra, AutoDiff, MatrixFunctions
  nlohmann-json3-dev       # JSON in the Qt-free libraries (motor, rig, channel-map files)
  libfast-float-dev        # daq/: the trial reader's number parser (header-only)
  libboost-dev             # Boost.Odeint (header-only) adaptive integrator in robots/
  qt6-base-dev             # app/: QCoreApplication, QCommandLineParser
  libsqlite3-dev sqlite3   # store/: the embedded database
  libsqlitecpp-dev         # store/: RAII Database/Statement/Transaction over SQLite (SQLiteCpp)
  libzstd-dev              # store/: trial blobs compressed with zstd (schema v4 on; the token layout, v6)
  zlib1g-dev               # store/: reading the blobs older rapids wrote (zlib, qCompress layout)
  libssl-dev               # store/: SHA-256 of rig files and of trials stored before schema v9 (OpenSSL libcrypto, SHA-NI)
  libxxhash-dev xxhash     # store/: XXH3-128, the trials' keys (schema v9); xxh128sum checks an exported trial
  python3-numpy python3-pandas  # tests/bench/peer/: the Python peer of rapid batch (benchmark)
  libcomedi-dev            # daq/: the comedi backend
  gcc-avr binutils-avr avr-libc  # electrical/firmware/: the USB bench firmware (ATmega2560)
  avrdude                  # electrical/firmware/: flashing it (make flash)
  libsimavr-dev libelf-dev # tests/hil/: the firmware in simavr (libelf: simavr's pkg-config)
  libgtest-dev libgmock-dev libbenchmark-dev
  python3-numpy python3-scipy python3-sympy  # tests/bench/peer/: the scipy peers of `rapid sim mip` and Switchblade upright (sim_vs_peer.py and its ctests)
  openscad                 # mechanical/: CAD sources rendered to STL in CI
  clang-format
  clang libclang-rt-14-dev  # tests/fuzz/: libFuzzer targets (scripts/fuzz.sh), clang's fuzzer runtime
  chromium python3-pil      # tests/report/: rapid report pages opened in headless Chromium, screenshots checked
  fonts-dejavu-core         # tests/report/: a font for the headless browser to draw the reports' text with
)
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#packages[@]} packages present"
  exit 0
fi
echo "install-deps: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -q
$SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
