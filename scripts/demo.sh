#!/usr/bin/env bash
# The nnref demo: the paper reproduced end to end, launch-free.
#
# Sets up on first use (scripts/setup.sh). Then, for each scenario (nominal, uncertain,
# compensated), starts recorder, controller, trajectory, (compensator) and plant as separate
# `ros2 run` processes in sim-time lockstep, waits for the run to finish, stops every process
# it started and checks that each exited cleanly. Finally it analyses the bags: a side-by-side
# metrics table and the paper's figures.
#
#   scripts/demo.sh [--duration S] [--scenario NAME] [--realtime] [--output DIR] [--publish]
#
# Writes bags/<scenario>.mcap, bags/figures/*.png, bags/results.md, bags/metrics.json and the
# logs of every process under bags/logs/<scenario>/ (--output DIR instead of bags/). --publish
# also copies the figures to docs/figures/ and the table into README.md (results markers).
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
SCENARIOS=(nominal uncertain compensated)
DURATION=5.0
TIMING=lockstep
PUBLISH=0
OUTPUT=''

usage() {
  sed -n '2,16p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'
}

fail() {
  echo "[demo] error: $*" >&2
  exit 2
}

while (($#)); do
  case "$1" in
    --duration)
      [[ $# -ge 2 ]] || fail '--duration needs a value in seconds'
      DURATION="$2"; shift 2 ;;
    --scenario)
      [[ $# -ge 2 ]] || fail '--scenario needs a name: nominal, uncertain or compensated'
      case "$2" in
        nominal|uncertain|compensated) SCENARIOS=("$2") ;;
        *) fail "unknown scenario '$2' (nominal, uncertain or compensated)" ;;
      esac
      shift 2 ;;
    --realtime) TIMING=realtime; shift ;;
    --publish) PUBLISH=1; shift ;;
    --output)
      [[ $# -ge 2 ]] || fail '--output needs a directory'
      OUTPUT="$(realpath -m -- "$2")"; shift 2 ;;
    -h|--help) usage; exit 0 ;;
    *) fail "unknown option '$1' (see --help)" ;;
  esac
done
if ! [[ "$DURATION" =~ ^[0-9]+([.][0-9]+)?$ ]] || ! awk "BEGIN{exit !($DURATION >= 0.005)}"; then
  fail "--duration must be a positive number of seconds (at least one 0.005 s step), got '$DURATION'"
fi
if ((PUBLISH)) && [[ ${#SCENARIOS[@]} -ne 3 || "$TIMING" != lockstep ]]; then
  fail '--publish needs all three scenarios in lockstep'
fi

[[ "$DURATION" == *.* ]] || DURATION="$DURATION.0"  # a ROS double parameter
"$ROOT/scripts/setup.sh" >"${TMPDIR:-/tmp}/nnref-setup.log" 2>&1 || {
  cat "${TMPDIR:-/tmp}/nnref-setup.log" >&2
  fail 'scripts/setup.sh failed (output above)'
}
# shellcheck source=scripts/env.sh
source "$ROOT/scripts/env.sh"
# shellcheck source=scripts/lib/graph.sh
source "$ROOT/scripts/lib/graph.sh"
cd "$ROOT"

BAGS="${OUTPUT:-$ROOT/bags}"
mkdir -p "$BAGS/logs" "$BAGS/figures" 2>/dev/null || fail "cannot create output directory $BAGS"
BAGS="$(cd "$BAGS" && pwd)"

on_signal() {
  echo
  echo '[demo] interrupted: stopping every process it started' >&2
  nnref_stop_all 10 >&2 || true
  exit 130
}
trap on_signal INT TERM

run_scenario() {
  local scenario="$1" logs="$BAGS/logs/$1" bag="$BAGS/$1.mcap" subscribers=3
  local timing=(-p "timing:=$TIMING")
  rm -rf "$logs"
  mkdir -p "$logs"
  mapfile -t ctrl_args < <(nnref_node_args controller "$scenario" "$ROOT")
  mapfile -t traj_args < <(nnref_node_args trajectory "$scenario" "$ROOT")
  mapfile -t plant_args < <(nnref_node_args plant "$scenario" "$ROOT")
  nnref_start recorder "$logs/recorder.log" recorder --ros-args \
    --params-file config/recorder.yaml -p "output:=$bag" -p overwrite:=true
  nnref_start controller "$logs/controller.log" controller "${ctrl_args[@]}" "${timing[@]}"
  if [[ "$scenario" == compensated ]]; then
    mapfile -t comp_args < <(nnref_node_args compensator "$scenario" "$ROOT")
    nnref_start compensator "$logs/compensator.log" compensator "${comp_args[@]}" "${timing[@]}"
    nnref_start trajectory "$logs/trajectory.log" trajectory "${traj_args[@]}" "${timing[@]}"
    subscribers=4
  else
    # No compensator: the task's trajectory is the controller's reference (a remapping).
    nnref_start trajectory "$logs/trajectory.log" trajectory "${traj_args[@]}" "${timing[@]}" \
      -r /desired_trajectory:=/controller/reference_trajectory
  fi
  nnref_start plant "$logs/plant.log" plant "${plant_args[@]}" "${timing[@]}" \
    -p "duration:=$DURATION" -p "lockstep.wait_for_subscribers:=$subscribers" \
    -p start_delay:=1.0 -p progress_period:=0.5

  local plant_pid="${NNREF_PIDS[$(nnref_index plant)]}" start=$SECONDS dead reached
  local limit=$((60 + ${DURATION%.*} * 20))
  while kill -0 "$plant_pid" 2>/dev/null; do
    if ! dead="$(nnref_check_alive)" && [[ "$dead" != plant ]]; then
      printf '\n'
      echo "[demo] error: $dead died during '$scenario'; its log:" \
        "${NNREF_LOGS[$(nnref_index "$dead")]}" >&2
      tail -n 5 "${NNREF_LOGS[$(nnref_index "$dead")]}" >&2 || true
      nnref_stop_all 5 >&2 || true
      exit 1
    fi
    if ((SECONDS - start > limit)); then
      printf '\n'
      echo "[demo] error: '$scenario' did not finish within ${limit} s; logs in $logs" >&2
      nnref_stop_all 5 >&2 || true
      exit 1
    fi
    reached="$(grep -o 'sim time [0-9.]* s' "$logs/plant.log" 2>/dev/null | tail -n 1 || true)"
    printf '\r[demo] %-11s %-22s (%3d s wall)' "$scenario" "${reached:-starting...}" \
      $((SECONDS - start))
    sleep 0.2
  done
  local plant_rc=0
  wait "$plant_pid" || plant_rc=$?
  printf '\r[demo] %-11s finished %s s of sim time in %d s wall\n' "$scenario" "$DURATION" \
    $((SECONDS - start))
  local stop_rc=0
  nnref_stop_all 10 >"$logs/stop.txt" || stop_rc=$?
  if [[ "$stop_rc" != 0 || "$plant_rc" != 0 ]]; then
    echo "[demo] error: '$scenario' did not exit cleanly (plant exit $plant_rc):" >&2
    cat "$logs/stop.txt" >&2
    exit 1
  fi
}

echo "[demo] $TIMING, ${DURATION} s of sim time per scenario: ${SCENARIOS[*]}"
for scenario in "${SCENARIOS[@]}"; do
  run_scenario "$scenario"
done

bags=()
labels=()
for scenario in "${SCENARIOS[@]}"; do
  bags+=("$BAGS/$scenario.mcap")
  labels+=(--label "$scenario")
done
echo
claims=()
((${#SCENARIOS[@]} == 3)) && claims=(--claims "$BAGS/claims.md")
ros2 run nnref analyze "${bags[@]}" "${labels[@]}" --figures "$BAGS/figures" \
  --markdown "$BAGS/results.md" "${claims[@]}"
ros2 run nnref analyze "${bags[@]}" "${labels[@]}" --json >"$BAGS/metrics.json"

if ((PUBLISH)); then
  python "$ROOT/scripts/lib/publish_results.py" "$BAGS" "$ROOT"
fi
echo
echo "[demo] bags:    ${bags[*]}"
echo "[demo] figures: $BAGS/figures/"
echo "[demo] table:   $BAGS/results.md (JSON: $BAGS/metrics.json)"
((${#claims[@]})) && echo "[demo] claims:  $BAGS/claims.md"
echo "[demo] logs:    $BAGS/logs/"
