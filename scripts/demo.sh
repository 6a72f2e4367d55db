#!/usr/bin/env bash
# The nnref demo: the paper reproduced end to end, launch-free.
#
# Sets up on first use (scripts/setup.sh). Then, for each scenario (by default the paper's
# three, nominal, uncertain, compensated, then the harsh pair, unknown_model and
# unknown_model_compensated), starts recorder, controller, trajectory, (compensator) and plant
# as separate `ros2 run` processes in sim-time lockstep, waits for the run to finish, stops
# every process it started and checks that each exited cleanly. Finally it analyses the bags:
# a side-by-side metrics table, the claims, the paper's figures (the harsh pair's own in
# figures/harsh/).
#
#   scripts/demo.sh [--duration S] [--scenario NAME] [--method LAW] [--policy FILE]
#                   [--realtime [--fifo]] [--output DIR] [--overwrite] [--publish]
#
# --scenario runs one scenario (any preset of nnref.core.scenarios). --method runs the
# compensated scenarios with another compensator law (network, paper, pi, policy, ... and
# installed plug-ins); --policy FILE runs them with a learned policy (method policy,
# policy.path FILE: a file of scripts/train.sh). --realtime runs the
# 200 Hz wall-clock mode instead of lockstep; --fifo then moves plant, controller, compensator
# and trajectory to SCHED_FIFO once they are up (needs CAP_SYS_NICE).
# Writes bags/<scenario>.mcap, bags/figures/*.png, bags/results.md, bags/claims.md,
# bags/metrics.json and the logs of every process under bags/logs/<scenario>/ (--output DIR
# instead of bags/). --publish also copies the figures to docs/figures/ and the tables into
# README.md (results and claims markers). An output directory that already holds what the demo
# writes (a bag, the logs or the tables of its scenarios, figures) is refused unless --overwrite.
# Its own ROS domain: without ROS_DOMAIN_ID a free one (no participant on it, reserved by no
# other run of this machine); with ROS_DOMAIN_ID that one, refused when an nnref node runs there.
# Each bag is checked at the end: a step missing on a step topic fails the demo before the
# analysis; a second publisher on a plant topic during a run (another graph or a foreign node)
# makes the run void: its table says so and the demo exits 1.
set -euo pipefail
# shellcheck source=scripts/lib/common.sh
source "$(dirname "${BASH_SOURCE[0]}")/lib/common.sh"
nnref_script demo

SCENARIO=''
DURATION=5.0
TIMING=lockstep
FIFO=0
PUBLISH=0
OUTPUT=''
LAW_ARGS=()
OVERWRITE=0

while (($#)); do
  case "$1" in
    --duration)
      [[ $# -ge 2 ]] || fail '--duration needs a value in seconds'
      DURATION="$2"; shift 2 ;;
    --scenario)
      [[ $# -ge 2 ]] || fail '--scenario needs a name, e.g. compensated'
      SCENARIO="$2"; shift 2 ;;
    --method)
      [[ $# -ge 2 && -n "$2" ]] || fail '--method needs a law name, e.g. pi'
      LAW_ARGS+=(-p "method:=$2"); shift 2 ;;
    --policy)
      [[ $# -ge 2 && -f "$2" ]] || fail '--policy needs an existing policy file (scripts/train.sh)'
      LAW_ARGS+=(-p method:=policy -p "policy.path:=$(realpath -- "$2")"); shift 2 ;;
    --realtime) TIMING=realtime; shift ;;
    --fifo) FIFO=1; shift ;;
    --publish) PUBLISH=1; shift ;;
    --overwrite) OVERWRITE=1; shift ;;
    --output)
      [[ $# -ge 2 ]] || fail '--output needs a directory'
      OUTPUT="$(realpath -m -- "$2")"; shift 2 ;;
    -h|--help) nnref_usage; exit 0 ;;
    *) fail "unknown option '$1' (see --help)" ;;
  esac
done
if ! nnref_duration_ok "$DURATION"; then
  fail "--duration must be a positive number of seconds (from one 0.005 s step to \
$NNREF_DURATION_MAX), got '$DURATION'"
fi
if ((PUBLISH)) && [[ -n "$SCENARIO" || "$TIMING" != lockstep || ${#LAW_ARGS[@]} -gt 0 ]]; then
  fail '--publish needs every demo scenario (no --scenario) in lockstep with their own laws'
fi
if ((FIFO)) && [[ "$TIMING" != realtime ]]; then
  fail '--fifo needs --realtime (lockstep waits for every step; real-time priorities only hurt it)'
fi

[[ "$DURATION" == *.* ]] || DURATION="$DURATION.0"  # a ROS double parameter
nnref_prepare
NNREF_COMPENSATOR_ARGS=("${LAW_ARGS[@]}")
if [[ -n "$SCENARIO" ]]; then
  nnref_check_scenario "$SCENARIO"
  # The whole list first: grep -q stops reading at a match (the writer then got EPIPE).
  cells="$(python -m nnref.lockstep.spec scenarios --cells)"
  if ((${#LAW_ARGS[@]})) && grep -qxF -- "$SCENARIO" <<<"$cells"; then
    fail "--method, --policy: '$SCENARIO' runs no compensator (e.g. compensated)"
  fi
  SCENARIOS=("$SCENARIO")
else
  mapfile -t SCENARIOS < <(python -m nnref.lockstep.spec scenarios --demo)
fi
if ((FIFO)) && ! nnref_fifo_available; then
  fail '--fifo: this user may not use SCHED_FIFO (needs CAP_SYS_NICE, e.g. root or rtprio)'
fi

BAGS="${OUTPUT:-$NNREF_REPO/bags}"
# What this run writes; a recording is never replaced without --overwrite (nothing touched).
existing=()
for scenario in "${SCENARIOS[@]}"; do
  for path in "$BAGS/$scenario.mcap" "$BAGS/logs/$scenario"; do
    [[ ! -e "$path" ]] || existing+=("$path")
  done
done
for path in "$BAGS"/{results.md,claims.md,metrics.json} "$BAGS"/figures/{,harsh/}*.png; do
  [[ ! -e "$path" ]] || existing+=("$path")
done
if ((${#existing[@]})) && ((!OVERWRITE)); then
  more=''
  ((${#existing[@]} == 1)) || more=" and $((${#existing[@]} - 1)) more"
  fail "$BAGS already holds a recording (${existing[0]}$more): --overwrite replaces it," \
    '--output DIR writes elsewhere'
fi
nnref_own_domain "${ROS_DOMAIN_ID:-}"
mkdir -p "$BAGS/logs" "$BAGS/figures" 2>/dev/null || fail "cannot create output directory $BAGS"
BAGS="$(cd "$BAGS" && pwd)"
RECORD_ARGS=()
((!OVERWRITE)) || RECORD_ARGS=(--overwrite)

on_signal() {
  echo
  echo '[demo] interrupted: stopping every process it started' >&2
  nnref_stop_all 10 >&2 || true
  exit 130
}
trap on_signal INT TERM

show_progress() {
  local reached
  reached="$(grep -o 'sim time [0-9.]* s' "$logs/plant.log" 2>/dev/null | tail -n 1 || true)"
  printf '\r[demo] %-11s %-22s (%3d s wall)' "$scenario" "${reached:-starting...}" "$1"
}

run_scenario() {
  local scenario="$1" logs="$BAGS/logs/$1" start=$SECONDS LOST_BEFORE=${#NNREF_LOST[@]}
  rm -rf "$logs"  # only there with --overwrite
  nnref_start_graph "$logs" --scenario "$scenario" --timing "$TIMING" \
    --record "$BAGS/$scenario.mcap" "${RECORD_ARGS[@]}" -- -p "duration:=$DURATION" \
    -p progress_period:=0.5
  if ((FIFO)) && ! nnref_realtime_fifo "$logs/plant.log"; then
    echo "[demo] error: '$scenario': could not move the graph to SCHED_FIFO" >&2
    nnref_stop_all 5 >&2 || true
    exit 1
  fi
  if ! nnref_wait_plant $((60 + ${DURATION%.*} * 20)) show_progress; then
    printf '\n'
    echo "[demo] error: '$scenario': $NNREF_WAIT_ERROR" >&2
    if [[ -n "$NNREF_WAIT_DEAD" ]]; then
      tail -n 5 "${NNREF_LOGS[$(nnref_index "$NNREF_WAIT_DEAD")]}" >&2 || true
    fi
    nnref_stop_all 5 >&2 || true
    exit 1
  fi
  printf '\r[demo] %-11s finished %s s of sim time in %d s wall\n' "$scenario" "$DURATION" \
    $((SECONDS - start))
  local stop_rc=0
  nnref_stop_all 10 >"$logs/stop.txt" || stop_rc=$?
  if [[ "$NNREF_PLANT_RC" != 0 ]]; then
    echo "[demo] error: '$scenario': the plant exited with status $NNREF_PLANT_RC:" \
      "$(nnref_error_line "$logs/plant.log")" >&2
    exit 1
  fi
  if [[ "$stop_rc" != 0 ]]; then
    echo "[demo] error: '$scenario' did not exit cleanly:" >&2
    cat "$logs/stop.txt" >&2
    exit 1
  fi
  # A recorder that died during the run (nnref_wait_plant warned): the scenario ran to its end,
  # its bag is incomplete; reported after the last scenario.
  if ((${#NNREF_LOST[@]} > LOST_BEFORE)); then
    FAILED_RECORDINGS+=("'$scenario': ${NNREF_LOST[-1]}")
    return 0
  fi
  # The bag itself: every step of every step topic, no second publisher on a plant topic.
  local problems line
  problems="$(nnref_check_recording "$BAGS/$scenario.mcap")" || true
  while IFS= read -r line; do
    case "$line" in
      '') ;;
      *': void: '*) VOID_RUNS+=("'$scenario': $line") ;;
      *) INCOMPLETE+=("'$scenario': $line") ;;
    esac
  done <<<"$problems"
}

echo "[demo] $TIMING, ${DURATION} s of sim time per scenario: ${SCENARIOS[*]}; on" \
  "$NNREF_DOMAIN_NOTE"
FAILED_RECORDINGS=()
INCOMPLETE=()
VOID_RUNS=()
for scenario in "${SCENARIOS[@]}"; do
  run_scenario "$scenario"
done
if ((${#FAILED_RECORDINGS[@]} + ${#INCOMPLETE[@]})); then
  for failed in "${FAILED_RECORDINGS[@]}"; do
    echo "[demo] error: the recording of $failed; the run completed, its bag is incomplete" >&2
  done
  for line in "${INCOMPLETE[@]}" "${VOID_RUNS[@]}"; do
    echo "[demo] error: $line" >&2
  done
  echo "[demo] no analysis: not every bag is complete (logs: $BAGS/logs/)" >&2
  exit 1
fi

# analyze SCENARIO... -- ARG...: `ros2 run nnref analyze` of the scenarios' bags (bags first,
# then a label per bag: the scenario's name) with the ARGs.
analyze() {
  local bags=() labels=()
  while [[ "$1" != -- ]]; do
    bags+=("$BAGS/$1.mcap")
    labels+=(--label "$1")
    shift
  done
  shift
  local rc=0
  ros2 run nnref analyze "${bags[@]}" "${labels[@]}" "$@" || rc=$?
  # 3 (nnref.analysis.cli.VOID_STATUS): a void run, its table says so; the demo fails below.
  ((rc == 0 || (rc == 3 && ${#VOID_RUNS[@]}))) || exit "$rc"
}

echo
if [[ -n "$SCENARIO" ]]; then
  analyze "${SCENARIOS[@]}" -- --figures "$BAGS/figures" --markdown "$BAGS/results.md"
else
  # One table of every scenario; the paper's figures from its three runs, the harsh pair's
  # own figures in figures/harsh/ (both as the graph spec names them).
  analyze "${SCENARIOS[@]}" -- --markdown "$BAGS/results.md" --claims "$BAGS/claims.md"
  mapfile -t paper < <(python -m nnref.lockstep.spec scenarios --paper)
  mapfile -t harsh < <(python -m nnref.lockstep.spec scenarios --harsh)
  analyze "${paper[@]}" -- --figures "$BAGS/figures" >/dev/null
  mkdir -p "$BAGS/figures/harsh"
  analyze "${harsh[@]}" -- --figures "$BAGS/figures/harsh" >/dev/null
fi
analyze "${SCENARIOS[@]}" -- --json >"$BAGS/metrics.json"

if ((PUBLISH && ${#VOID_RUNS[@]} == 0)); then  # void results are never published
  python "$NNREF_REPO/scripts/lib/publish_results.py" "$BAGS" "$NNREF_REPO"
fi
echo
bags=("${SCENARIOS[@]/#/$BAGS/}")
echo "[demo] bags:    ${bags[*]/%/.mcap}"
echo "[demo] figures: $BAGS/figures/"
echo "[demo] table:   $BAGS/results.md (JSON: $BAGS/metrics.json)"
[[ -n "$SCENARIO" ]] || echo "[demo] claims:  $BAGS/claims.md"
echo "[demo] logs:    $BAGS/logs/"
if ((${#VOID_RUNS[@]})); then
  for line in "${VOID_RUNS[@]}"; do
    echo "[demo] error: $line" >&2
  done
  echo '[demo] error: void runs: their results are not those of this graph (the table says so)' >&2
  exit 1
fi
