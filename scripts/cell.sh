#!/usr/bin/env bash
# The robot cell without the compensator: plant, sealed controller and task as separate
# `ros2 run` processes, like an industrial controller that cannot be opened. Put
# scripts/compensator.sh in front of it (another shell), or run it --direct.
#
#   scripts/cell.sh [--scenario nominal|uncertain] [--duration S] [--direct] [--realtime]
#                   [--record FILE.mcap] [--logs DIR]
#
# --duration 0 runs until Ctrl-C (default 5 s of sim time). --direct remaps the task onto the
# controller's reference (no compensator). In lockstep the plant waits for the compensator
# before its first step. --logs: the per-process logs (default bags/logs/cell). Ctrl-C or
# SIGTERM stops every process this script started.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
SCENARIO=uncertain
DURATION=5.0
DIRECT=0
TIMING=lockstep
RECORD=''
LOGS=''

fail() {
  echo "[cell] error: $*" >&2
  exit 2
}

while (($#)); do
  case "$1" in
    --scenario)
      [[ $# -ge 2 ]] || fail '--scenario needs a name: nominal or uncertain'
      case "$2" in nominal|uncertain) SCENARIO="$2" ;; *) fail "unknown scenario '$2'" ;; esac
      shift 2 ;;
    --duration)
      [[ $# -ge 2 ]] || fail '--duration needs seconds'
      DURATION="$2"; shift 2 ;;
    --direct) DIRECT=1; shift ;;
    --realtime) TIMING=realtime; shift ;;
    --record)
      [[ $# -ge 2 ]] || fail '--record needs a file name'
      RECORD="$(realpath -m -- "$2")"; shift 2 ;;
    --logs)
      [[ $# -ge 2 ]] || fail '--logs needs a directory'
      LOGS="$(realpath -m -- "$2")"; shift 2 ;;
    -h|--help) sed -n '2,12p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) fail "unknown option '$1' (see --help)" ;;
  esac
done

# shellcheck source=scripts/lib/graph.sh
source "$ROOT/scripts/lib/graph.sh"  # first: nnref_duration_ok checks before anything starts
nnref_duration_ok "$DURATION" 1 || fail "--duration needs seconds: 0 (until Ctrl-C) or \
0.005 (one step) to $NNREF_DURATION_MAX, got '$DURATION'"
[[ "$DURATION" == *.* ]] || DURATION="$DURATION.0"  # a ROS double parameter
"$ROOT/scripts/setup.sh" >/dev/null || fail 'scripts/setup.sh failed'
# shellcheck source=scripts/env.sh
source "$ROOT/scripts/env.sh"
cd "$ROOT"
LOGS="${LOGS:-$ROOT/bags/logs/cell}"
mkdir -p "$LOGS" 2>/dev/null || fail "cannot create the log directory $LOGS"

trap 'echo "[cell] stopping"; nnref_stop_all 10 || true; exit 130' INT TERM

subscribers=3
if [[ -n "$RECORD" ]]; then
  # The recorder subscribes /joint_states (which the plant counts before its first step) only
  # once it hears every other node, the compensator on another host included: a node
  # discovered late would otherwise miss its first steps in the bag.
  awaited=/ft_sensor/wrench,/controller/reference_trajectory,/controller/target_wrench
  awaited+=,/controller/joint_command
  ((DIRECT)) || awaited+=,/desired_trajectory,/compensator/correction
  nnref_start recorder "$LOGS/recorder.log" recorder --ros-args \
    --params-file config/recorder.yaml -p "output:=$RECORD" \
    -p "wait_for_publishers:=[$awaited]"
  subscribers=$((subscribers + 1))
fi
mapfile -t ctrl_args < <(nnref_node_args controller "$SCENARIO" "$ROOT")
mapfile -t traj_args < <(nnref_node_args trajectory "$SCENARIO" "$ROOT")
mapfile -t plant_args < <(nnref_node_args plant "$SCENARIO" "$ROOT")
nnref_start controller "$LOGS/controller.log" controller "${ctrl_args[@]}" -p "timing:=$TIMING"
if ((DIRECT)); then
  nnref_start trajectory "$LOGS/trajectory.log" trajectory "${traj_args[@]}" \
    -p "timing:=$TIMING" -r /desired_trajectory:=/controller/reference_trajectory
  subscribers=$((subscribers - 1))
else
  nnref_start trajectory "$LOGS/trajectory.log" trajectory "${traj_args[@]}" -p "timing:=$TIMING"
fi
nnref_start plant "$LOGS/plant.log" plant "${plant_args[@]}" -p "timing:=$TIMING" \
  -p "duration:=$DURATION" -p "lockstep.wait_for_subscribers:=$subscribers" \
  -p start_delay:=1.0
echo "[cell] $SCENARIO, $TIMING; logs in $LOGS"
((DIRECT)) || echo '[cell] waiting for a compensator on /desired_trajectory (scripts/compensator.sh)'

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
  echo "[cell] error: the recording failed ($lost); $RECORD is incomplete" >&2
done
((${#NNREF_LOST[@]} == 0)) || exit 1
