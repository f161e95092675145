# The prologue the lot scripts share (batch_alternate.sh, batch_side_by_side.sh, wal_peak.sh),
# sourced by each after `set -euo pipefail`: from the repository's root, a usage message from
# the script's own header comment, the checks of its arguments, and a scratch directory removed
# on exit. Not a script of its own.
#
#   lot_script_args MIN_ARGS "$@"   the header comment and exit 2 with fewer arguments
#   lot_script_lot DIR               exit 2 unless DIR is a folder
#   lot_script_binary FILE           exit 2 unless FILE is an executable
#   lot_script_workdir NAME          $work: a fresh directory, removed when the script exits
# and $rig: RIG, else the repository's fixture rig.
cd "$(dirname "$0")/../.."
rig=${RIG:-fixtures/rig/rapid-rig.json}

lot_script_args() {
  local min=$1
  shift
  if [ $# -lt "$min" ]; then
    # The comment lines after the shebang, up to the first line that is not a comment.
    awk 'NR == 1 { next } /^#/ { sub(/^# ?/, ""); print; next } { exit }' "$0" >&2
    exit 2
  fi
}

lot_script_lot() {
  [ -d "$1" ] || { echo "not a folder: $1" >&2; exit 2; }
}

lot_script_binary() {
  [ -x "$1" ] || { echo "not an executable: $1" >&2; exit 2; }
}

lot_script_workdir() {
  work=$(mktemp -d "${TMPDIR:-/tmp}/rapid-$1.XXXXXX")
  trap 'rm -rf "$work"' EXIT
}
