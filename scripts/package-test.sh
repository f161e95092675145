#!/usr/bin/env bash
# Makes the Debian packages from a Release build (cpack -G DEB), checks that the runtime package
# depends on the package of every library rapid links, unpacks both into a scratch root
# (dpkg-deb -x) and runs the installed files with the source tree out of reach (hidden under an
# empty mount where the kernel lets an unprivileged user do that): `rapid --help`,
# the main job of scripts/demo.sh, a robot design from the installed parameter files, and a
# controller build against the installed rapid-dev.
# Usage: scripts/package-test.sh [BUILD_DIR]     (default build/, made by scripts/build.sh)
set -euo pipefail
cd "$(dirname "$0")/.."
src=$(pwd)
build=$(cd "${1:-build}" && pwd)
scratch=$(mktemp -d /tmp/rapid-package.XXXXXX)
trap 'rm -rf "$scratch"' EXIT
fail() { echo "package-test: $*" >&2; exit 1; }

(cd "$build" && cpack -G DEB -B "$scratch/debs" >"$scratch/cpack.log" 2>&1) ||
  { cat "$scratch/cpack.log" >&2; fail "cpack failed"; }
runtime=$(ls "$scratch"/debs/rapid_*.deb)
dev=$(ls "$scratch"/debs/rapid-dev_*.deb)
root="$scratch/root"
dpkg-deb -x "$runtime" "$root"
dpkg-deb -x "$dev" "$root"
rapid="$root/usr/bin/rapid"
echo "package-test: $(basename "$runtime"): Depends: $(dpkg-deb -f "$runtime" Depends)"
echo "package-test: $(basename "$dev"): Depends: $(dpkg-deb -f "$dev" Depends)"

# Every library the binary itself needs (DT_NEEDED) is in a package the runtime package depends on.
depends=" $(dpkg-deb -f "$runtime" Depends | sed 's/([^)]*)//g; s/,/ /g') "
for needed in $(objdump -p "$rapid" | awk '/NEEDED/ {print $2}'); do
  # "libx.so.1 => /lib/.../libx.so.1 (0x...)", or for the loader "/lib64/ld-linux...so.2 (0x...)"
  path=$(ldd "$rapid" | awk -v n="$needed" '$1 == n {print $3} $1 ~ ("/" n "$") {print $1}')
  [ -n "$path" ] || fail "$needed: not found by ldd"
  owner=""
  for candidate in "$path" "$(readlink -f "$path")" "/usr$path" "/usr$(readlink -f "$path")"; do
    owner=$(dpkg -S "$candidate" 2>/dev/null | head -1 | cut -d: -f1) && [ -n "$owner" ] && break
  done
  [ -n "$owner" ] || fail "$needed ($path): no package owns it"
  case "$depends" in
    *" $owner "*) ;;
    *) fail "rapid needs $needed from $owner, which its Depends does not name" ;;
  esac
done
echo "package-test: every library rapid links comes from a package it depends on"

# The installed binary has no way to the source tree: no path into it is compiled in, and it
# runs from a scratch directory with a clean environment.
if grep -qaF "$src" "$rapid"; then fail "the installed rapid contains the source path $src"; fi
# Where unprivileged user namespaces are allowed (util-linux unshare), an empty tmpfs is mounted
# over the source and build trees for each command, as if the checkout had been moved away.
hide=()
if unshare -rm true 2>/dev/null; then
  # sh -c SCRIPT BUILD SRC CMD...: $0 is the build tree (first: it may lie inside the source tree).
  hide=(unshare -rm sh -c 'mount -t tmpfs none "$0" && mount -t tmpfs none "$1" && shift && exec "$@"'
        "$build" "$src")
  echo "package-test: the source and build trees are hidden (empty tmpfs) from the installed files"
else
  echo "package-test: no user namespaces: the installed files run beside the source tree (cwd and environment clean)"
fi
run() { (cd "$scratch" && env -i PATH=/usr/bin:/bin HOME="$scratch/home" LANG=C.UTF-8 "${hide[@]}" "$@"); }
run "$rapid" --help >"$scratch/help.txt" || fail "rapid --help failed"
grep -q "^  run " "$scratch/help.txt" || fail "rapid --help does not list the commands"
grep -qxF "  $root/usr/share/rapid" "$scratch/help.txt" ||
  { cat "$scratch/help.txt" >&2; fail "rapid --help does not name $root/usr/share/rapid as its data"; }

start=$(date +%s%N)
run "$rapid" run --backend sim --motor maxon-amax22-64 --serial DEMO-001 --bolts 4 --nuts 0 \
  --out "$scratch/demo-trial.csv" >"$scratch/run.txt" 2>&1 || { cat "$scratch/run.txt" >&2; fail "the main job failed"; }
end=$(date +%s%N)
grep -q "J_E" "$scratch/run.txt" || { cat "$scratch/run.txt" >&2; fail "the main job printed no J_E"; }
[ -s "$scratch/demo-trial.csv" ] || fail "the main job wrote no trial"
echo "package-test: main job from the installed files in $(( (end - start) / 1000000 )) ms"
# The robot models and the channel maps come from the installed data too.
run "$rapid" design switchblade >"$scratch/design.txt" 2>&1 ||
  { cat "$scratch/design.txt" >&2; fail "rapid design switchblade (installed robot parameters) failed"; }
run "$rapid" devices --dev-dir "$scratch" --channel-map ni-pci-6221 >"$scratch/devices.txt" 2>&1 ||
  { cat "$scratch/devices.txt" >&2; fail "rapid devices --channel-map ni-pci-6221 (installed map) failed"; }
# $RAPID_DATA_DIR overrides the installed data: an empty one has no motors.
status=0
run env RAPID_DATA_DIR="$scratch/no-data" "$rapid" run --motor maxon-amax22-64 --serial S \
  --bolts 0 >"$scratch/override.txt" 2>&1 || status=$?
[ "$status" = 2 ] && grep -qF "not a name in $scratch/no-data/motors" "$scratch/override.txt" ||
  { cat "$scratch/override.txt" >&2; fail "RAPID_DATA_DIR did not override the installed data (exit $status)"; }

# rapid-dev: the controller project builds against the unpacked /usr and runs.
cmake -S "$src/tests/consumer" -B "$scratch/consumer" -G Ninja -DCMAKE_PREFIX_PATH="$root/usr" \
  >"$scratch/consumer.log" 2>&1 || { cat "$scratch/consumer.log" >&2; fail "consumer configure failed"; }
cmake --build "$scratch/consumer" >>"$scratch/consumer.log" 2>&1 ||
  { cat "$scratch/consumer.log" >&2; fail "consumer build failed"; }
run "$scratch/consumer/controller" && run "$scratch/consumer/model" || fail "consumer programs failed"
echo "package-test: ok"
