#!/usr/bin/env bash
# The robot cell without the compensator: plant, sealed controller and task as separate
# `ros2 run` processes, like an industrial controller that cannot be opened. Put
# scripts/compensator.sh in front of it (another shell), or run it --direct.
#
#   scripts/cell.sh [--scenario CELL] [--duration S] [--direct] [--realtime]
#                   [--record FILE.mcap]
#
# CELL: a scenario without compensator (nominal, uncertain (default), unknown_model).
# --duration 0 runs until Ctrl-C (default 5 s of sim time). --direct remaps the task onto the
# controller's reference (no compensator). In lockstep the plant waits for the compensator
# before its first step. Ctrl-C or SIGTERM stops every process this script started.
set -euo pipefail
# shellcheck source=scripts/lib/common.sh
source "$(dirname "${BASH_SOURCE[0]}")/lib/common.sh"
nnref_script cell

SCENARIO=uncertain
DURATION=5.0
COMPENSATOR=(--compensator yes --elsewhere compensator)
TIMING=lockstep
RECORD=()

while (($#)); do
  case "$1" in
    --scenario)
      [[ $# -ge 2 ]] || fail '--scenario needs the name of a cell, e.g. uncertain'
      SCENARIO="$2"; shift 2 ;;
    --duration)
      [[ $# -ge 2 && "$2" =~ ^[0-9]+([.][0-9]+)?$ ]] || fail '--duration needs seconds >= 0'
      DURATION="$2"; shift 2 ;;
    --direct) COMPENSATOR=(--compensator no); shift ;;
    --realtime) TIMING=realtime; shift ;;
    --record)
      [[ $# -ge 2 ]] || fail '--record needs a file name'
      RECORD=(--record "$(realpath -m -- "$2")"); shift 2 ;;
    -h|--help) nnref_usage; exit 0 ;;
    *) fail "unknown option '$1' (see --help)" ;;
  esac
done

[[ "$DURATION" == *.* ]] || DURATION="$DURATION.0"  # a ROS double parameter
nnref_prepare
nnref_check_scenario "$SCENARIO" --cells
LOGS="$NNREF_REPO/bags/logs/cell"
mkdir -p "$LOGS"

trap 'echo "[cell] stopping"; nnref_stop_all 10 || true; exit 130' INT TERM

nnref_start_graph "$LOGS" --scenario "$SCENARIO" --timing "$TIMING" "${COMPENSATOR[@]}" \
  "${RECORD[@]}" -- -p "duration:=$DURATION"
echo "[cell] $SCENARIO, $TIMING; logs in $LOGS"
[[ "${COMPENSATOR[1]}" == no ]] \
  || echo '[cell] waiting for a compensator on /desired_trajectory (scripts/compensator.sh)'

# --duration 0 runs until Ctrl-C: no time limit on the wait.
if ! nnref_wait_plant $((${DURATION%.*} > 0 ? 60 + ${DURATION%.*} * 20 : 1 << 40)); then
  echo "[cell] error: $NNREF_WAIT_ERROR" >&2
  nnref_stop_all 5 || true
  exit 1
fi
rc=$NNREF_PLANT_RC
stop_rc=0
nnref_stop_all 10 || stop_rc=$?
[[ "$rc" == 0 && "$stop_rc" == 0 ]] || { echo "[cell] error: unclean exit" >&2; exit 1; }
echo "[cell] done: $(grep -o 'finished .*' "$LOGS/plant.log" | tail -n 1)"
