#!/usr/bin/env bash
# Start only the neural reference compensator, in front of a running cell (scripts/cell.sh):
# it reads /desired_trajectory and the sensors and publishes /controller/reference_trajectory.
#
#   scripts/compensator.sh [--mode learn|frozen|off] [--load WEIGHTS.json]
#                          [--save WEIGHTS.json] [--realtime]
#
# Runs in the foreground until Ctrl-C or SIGTERM (then it saves the weights if --save).
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
args=()

fail() {
  echo "[compensator] error: $*" >&2
  exit 2
}

while (($#)); do
  case "$1" in
    --mode)
      [[ $# -ge 2 ]] || fail '--mode needs learn, frozen or off'
      case "$2" in learn|frozen|off) args+=(-p "mode:=$2") ;; *) fail "unknown mode '$2'" ;; esac
      shift 2 ;;
    --load)
      [[ $# -ge 2 && -f "$2" ]] || fail "--load needs an existing weights file"
      args+=(-p "weights.load_path:=$(realpath -- "$2")"); shift 2 ;;
    --save)
      [[ $# -ge 2 ]] || fail '--save needs a file name'
      args+=(-p "weights.save_path:=$(realpath -m -- "$2")"); shift 2 ;;
    --realtime) args+=(-p timing:=realtime); shift ;;
    -h|--help) sed -n '2,8p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) fail "unknown option '$1' (see --help)" ;;
  esac
done

"$ROOT/scripts/setup.sh" >/dev/null || fail 'scripts/setup.sh failed'
# shellcheck source=scripts/env.sh
source "$ROOT/scripts/env.sh"
cd "$ROOT"
exec ros2 run nnref compensator --ros-args --params-file config/compensator.yaml \
  --params-file config/scenarios/compensated.yaml "${args[@]}"
