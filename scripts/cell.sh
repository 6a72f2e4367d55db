#!/usr/bin/env bash
# The robot cell without the compensator: plant, sealed controller and task as separate
# `ros2 run` processes, like an industrial controller that cannot be opened. Put
# scripts/compensator.sh in front of it (another shell), or run it --direct.
#
#   scripts/cell.sh [--scenario CELL] [--duration S] [--direct] [--realtime]
#                   [--record FILE.mcap] [--logs DIR]
#
# CELL: a scenario without compensator (nominal, uncertain (default), unknown_model).
# --duration 0 runs until Ctrl-C (default 5 s of sim time). --direct remaps the task onto the
# controller's reference (no compensator). In lockstep the plant waits for the compensator
# before its first step. --logs: the per-process logs (default bags/logs/cell). Ctrl-C or
# SIGTERM stops every process this script started. A recorder that fails during the run (a full
# disk) is reported and the cell runs on unrecorded; the script then exits 1. On ROS_DOMAIN_ID
# (the compensator's too): refused with one line when a node it would start already runs there.
# A recorded run is checked at the end: a step missing on a step topic, or a second publisher
# on a plant topic during the run (another graph or a foreign node: the run is void), is one
# line each and exit 1.
set -euo pipefail
# shellcheck source=scripts/lib/common.sh
source "$(dirname "${BASH_SOURCE[0]}")/lib/common.sh"
nnref_script cell

SCENARIO=uncertain
DURATION=5.0
COMPENSATOR=(--compensator yes --elsewhere compensator)
TIMING=lockstep
RECORD=()
LOGS=''

while (($#)); do
  case "$1" in
    --scenario)
      [[ $# -ge 2 ]] || fail '--scenario needs the name of a cell, e.g. uncertain'
      SCENARIO="$2"; shift 2 ;;
    --duration)
      [[ $# -ge 2 ]] || fail '--duration needs seconds'
      DURATION="$2"; shift 2 ;;
    --direct) COMPENSATOR=(--compensator no); shift ;;
    --realtime) TIMING=realtime; shift ;;
    --record)
      [[ $# -ge 2 ]] || fail '--record needs a file name'
      RECORD=(--record "$(realpath -m -- "$2")"); shift 2 ;;
    --logs)
      [[ $# -ge 2 ]] || fail '--logs needs a directory'
      LOGS="$(realpath -m -- "$2")"; shift 2 ;;
    -h|--help) nnref_usage; exit 0 ;;
    *) fail "unknown option '$1' (see --help)" ;;
  esac
done

nnref_duration_ok "$DURATION" 1 || fail "--duration needs seconds: 0 (until Ctrl-C) or \
0.005 (one step) to $NNREF_DURATION_MAX, got '$DURATION'"
[[ "$DURATION" == *.* ]] || DURATION="$DURATION.0"  # a ROS double parameter
nnref_prepare
nnref_check_scenario "$SCENARIO" --cells
LOGS="${LOGS:-$NNREF_REPO/bags/logs/cell}"
mkdir -p "$LOGS" 2>/dev/null || fail "cannot create the log directory $LOGS"

GRAPH=(--scenario "$SCENARIO" --timing "$TIMING" "${COMPENSATOR[@]}" "${RECORD[@]}")
mapfile -t NODES < <(nnref_graph_nodes "${GRAPH[@]}")
nnref_refuse_running "${NODES[@]}"

trap 'echo "[cell] stopping"; nnref_stop_all 10 || true; exit 130' INT TERM

nnref_start_graph "$LOGS" "${GRAPH[@]}" -- -p "duration:=$DURATION"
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
if [[ "$rc" != 0 ]]; then
  echo "[cell] error: the plant exited with status $rc: $(nnref_error_line "$LOGS/plant.log")" >&2
  exit 1
fi
[[ "$stop_rc" == 0 ]] || { echo "[cell] error: unclean exit" >&2; exit 1; }
echo "[cell] done: $(grep -o 'finished .*' "$LOGS/plant.log" | tail -n 1)"
# The run completed without a recorder that died during it (nnref_wait_plant warned then):
# the recording is incomplete, so the script fails.
for lost in "${NNREF_LOST[@]}"; do
  echo "[cell] error: the recording failed ($lost); ${RECORD[1]} is incomplete" >&2
done
((${#NNREF_LOST[@]} == 0)) || exit 1
if ((${#RECORD[@]})) && ! problems="$(nnref_check_recording "${RECORD[1]}")"; then
  while IFS= read -r line; do
    echo "[cell] error: $line" >&2
  done <<<"$problems"
  exit 1
fi
