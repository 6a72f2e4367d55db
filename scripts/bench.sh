#!/usr/bin/env bash
# nnref benchmarks (issue 8): one table, ratios measured in the same run, and a BENCH line.
#
#   scripts/bench.sh [--quick] [--duration S] [--rt-duration S] [--repeats N]
#                    [--rt-sched fifo|other] [--output DIR] [--overwrite]
#
# Stages: core (ROS-free closed loop on the fused path (numba) and the python path (the objects)
# in one run, with their ratio; the first compilation; network and plant kernels compiled and in
# Python),
# in-process lockstep graph (SingleThreadedExecutor, EventsExecutor; with and without the probe),
# multi-process lockstep graph (separate `ros2 run` processes, without and with the recorder),
# the machine's own timing floor (a bare 200 Hz loop), real-time mode at 200 Hz with the recorder
# and a timing probe, the same across two hosts (the cell on host A, the compensator on host B:
# network namespaces and a veth pair, needs root; lockstep and real time, the reference latency
# at the controller), recorder throughput (bursts from a test publisher), peak RSS of each node
# process. --duration: sim seconds of the lockstep runs (default 5); --rt-duration: wall seconds
# of the real-time run and of the floor loop (default 30); --rt-sched: fifo (default, where
# permitted) moves plant, controller, compensator and trajectory to SCHED_FIFO once the graph is
# up, other leaves every process on the default policy; --quick: tiny sizes for a smoke run.
# Writes DIR (default bags/bench)/*.json, logs and bags (a DIR with bags: refused unless
# --overwrite); prints the table of `python -m nnref.bench.report DIR`, whose last line is the
# BENCH line. Its ROS processes run on a domain of their own (a free one, or NNREF_BENCH_DOMAIN);
# its bags are checked for every step (and no second publisher on a plant topic).
set -euo pipefail
# shellcheck source=scripts/lib/common.sh
source "$(dirname "${BASH_SOURCE[0]}")/lib/common.sh"
nnref_script bench

DURATION=5.0
RT_DURATION=30
REPEATS=5
GRAPH_REPEATS=3
RATES=(1000 2000 5000 10000 20000 40000)
BURST_SECONDS=2
OUTPUT=''
RT_SCHED=fifo
CORE_ARGS=()
OVERWRITE=0

number() {
  [[ "$2" =~ ^[0-9]+([.][0-9]+)?$ ]] && awk "BEGIN{exit !($2 > 0)}" \
    || fail "$1 must be a positive number, got '$2'"
}

while (($#)); do
  case "$1" in
    --quick)
      DURATION=0.5; RT_DURATION=3; REPEATS=1; GRAPH_REPEATS=1; RATES=(500 2000)
      BURST_SECONDS=0.5; CORE_ARGS=(--no-compile); shift ;;
    --duration) [[ $# -ge 2 ]] || fail '--duration needs seconds'; DURATION="$2"; shift 2 ;;
    --rt-duration)
      [[ $# -ge 2 ]] || fail '--rt-duration needs seconds'; RT_DURATION="$2"; shift 2 ;;
    --repeats)
      [[ $# -ge 2 && "$2" =~ ^[1-9][0-9]*$ ]] || fail '--repeats needs an integer >= 1'
      REPEATS="$2"; GRAPH_REPEATS="$2"; shift 2 ;;
    --output) [[ $# -ge 2 ]] || fail '--output needs a directory'; OUTPUT="$2"; shift 2 ;;
    --overwrite) OVERWRITE=1; shift ;;
    --rt-sched)
      [[ $# -ge 2 && ( "$2" == fifo || "$2" == other ) ]] || fail '--rt-sched needs fifo or other'
      RT_SCHED="$2"; shift 2 ;;
    -h|--help) nnref_usage; exit 0 ;;
    *) fail "unknown option '$1' (see --help)" ;;
  esac
done
number --duration "$DURATION"
number --rt-duration "$RT_DURATION"
# ROS parameters are typed: durations go to the nodes as doubles.
DURATION="$(awk "BEGIN{printf \"%.3f\", $DURATION}")"
RT_DURATION="$(awk "BEGIN{printf \"%.3f\", $RT_DURATION}")"

nnref_prepare

OUT="${OUTPUT:-$NNREF_REPO/bags/bench}"
BAGS=("$OUT"/*.mcap)
if [[ -e "${BAGS[0]}" ]] && ((!OVERWRITE)); then
  fail "$OUT already holds recordings (${BAGS[0]}): --overwrite replaces them, --output DIR" \
    'writes elsewhere'
fi
# Every ROS process of this run on its own domain, away from other runs on this machine.
nnref_own_domain "${NNREF_BENCH_DOMAIN:-}"
mkdir -p "$OUT/logs" 2>/dev/null || fail "cannot create output directory $OUT"
OUT="$(cd "$OUT" && pwd)"
rm -f "$OUT"/*.json "$OUT"/memory.txt "$OUT"/*.mcap "$OUT"/probe.txt

cleanup() {
  nnref_stop_all 5 >/dev/null 2>&1 || true
}
on_signal() {
  echo '[bench] interrupted: stopping every process it started' >&2
  cleanup
  exit 130
}
trap on_signal INT TERM
trap cleanup EXIT

# vmhwm PID: peak resident set size [kB] of a live process (empty when it is gone).
vmhwm() {
  awk '/^VmHWM:/ {print $2}' "/proc/$1/status" 2>/dev/null || true
}

declare -A PEAK=()
# sample_memory: remember the VmHWM of every started process (it only grows while alive).
sample_memory() {
  local i kb
  for i in "${!NNREF_PIDS[@]}"; do
    kb="$(vmhwm "${NNREF_PIDS[$i]}")"
    [[ -n "$kb" ]] && PEAK[${NNREF_NAMES[$i]}]="$kb"
  done
  return 0
}

# write_memory PHASE: append 'PHASE name kB' lines of the sampled peaks.
write_memory() {
  local name
  for name in "${!PEAK[@]}"; do
    echo "$1 $name ${PEAK[$name]}" >>"$OUT/memory.txt"
  done
  PEAK=()
}

# wait_plant LIMIT PHASE: wait (at most LIMIT s) for the plant to exit, sampling memory; fail if
# a process dies, the time is up or the plant exits non-zero.
wait_plant() {
  if ! nnref_wait_plant "$1" sample_memory; then
    echo "[bench] error: $2: $NNREF_WAIT_ERROR" >&2
    return 1
  fi
  ((NNREF_PLANT_RC == 0)) || { echo "[bench] error: the plant of $2 exited non-zero" >&2; return 1; }
}

# stop_graph PHASE [BAG]: sample memory, stop everything, fail on an unclean exit; then fail
# when BAG lacks a step or the run is void (nnref_check_recording, one line each).
stop_graph() {
  local problems line
  sample_memory
  write_memory "$1"
  nnref_stop_all 10 >"$OUT/logs/stop-$1.txt" || {
    echo "[bench] error: $1: a process did not exit cleanly:" >&2
    cat "$OUT/logs/stop-$1.txt" >&2
    return 1
  }
  if [[ -n "${2:-}" ]] && ! problems="$(nnref_check_recording "$2")"; then
    while IFS= read -r line; do
      echo "[bench] error: $1: $line" >&2
    done <<<"$problems"
    return 1
  fi
}

echo "[bench] core: ROS-free closed loop (fused and python paths), network, plant" \
  "($REPEATS repeats)"
python -m nnref.bench.core_bench --duration "$DURATION" --repeats "$REPEATS" \
  "${CORE_ARGS[@]}" --output "$OUT/core.json" >"$OUT/logs/core.txt"

echo "[bench] in-process lockstep graph, both executors ($GRAPH_REPEATS repeats)"
timeout 600 python -m nnref.bench.graph_bench --duration "$DURATION" \
  --repeats "$GRAPH_REPEATS" --output "$OUT/graph.json" >"$OUT/logs/graph.txt" 2>&1 \
  || { tail -n 20 "$OUT/logs/graph.txt" >&2; fail 'in-process graph benchmark failed'; }

echo "[bench] multi-process lockstep graph (${DURATION} s sim), without the recorder"
nnref_start_graph "$OUT/logs/lockstep" --scenario compensated -- -p "duration:=$DURATION"
wait_plant "$((60 + ${DURATION%.*} * 20))" lockstep || fail 'multi-process lockstep run failed'
stop_graph lockstep || fail 'multi-process lockstep run did not stop cleanly'
python -m nnref.bench.process_bench span "$OUT/logs/lockstep/plant.log" \
  --output "$OUT/multiproc.json" >/dev/null

echo "[bench] multi-process lockstep graph (${DURATION} s sim), with the recorder (as the demo)"
nnref_start_graph "$OUT/logs/lockstep-recorded" --scenario compensated \
  --record "$OUT/lockstep.mcap" --overwrite -- -p "duration:=$DURATION"
wait_plant "$((60 + ${DURATION%.*} * 20))" lockstep-recorded \
  || fail 'multi-process lockstep run (recorded) failed'
stop_graph lockstep-recorded "$OUT/lockstep.mcap" \
  || fail 'multi-process lockstep run (recorded) did not stop cleanly or its bag is incomplete'
python -m nnref.bench.process_bench span "$OUT/logs/lockstep-recorded/plant.log" \
  --output "$OUT/multiproc_recorded.json" >/dev/null

nnref_fifo_graph
FIFO_NODES=("${NNREF_FIFO_GRAPH[@]}" probe:50)
FIFO_PRIO=0
if [[ "$RT_SCHED" == fifo ]]; then
  if nnref_fifo_available; then
    FIFO_PRIO=80
  else
    echo '[bench] SCHED_FIFO is not permitted here (needs CAP_SYS_NICE): real-time run on' \
      'the default policy' >&2
    RT_SCHED=other
  fi
fi
echo "[bench] machine floor: a bare 200 Hz loop for ${RT_DURATION} s (policy: $RT_SCHED)"
python -m nnref.bench.machine floor --duration "$RT_DURATION" --fifo "$FIFO_PRIO" \
  --output "$OUT/floor.json" >/dev/null

echo "[bench] real-time mode, 200 Hz for ${RT_DURATION} s (recorder and timing probe on)"
mkdir -p "$OUT/logs/realtime"
nnref_spawn probe "$OUT/logs/realtime/probe.log" python -m nnref.bench.timing_probe \
  --output "$OUT/probe.txt" --max-seconds "$((120 + ${RT_DURATION%.*}))"
# The timing probe is a fifth /joint_states subscriber.
STEAL0="$(python -m nnref.bench.machine steal)"
nnref_start_graph "$OUT/logs/realtime" --scenario compensated --timing realtime \
  --record "$OUT/realtime.mcap" --overwrite --probe -- -p "duration:=$RT_DURATION"
SCHED_LABEL=SCHED_OTHER
if [[ "$RT_SCHED" == fifo ]]; then
  nnref_realtime_fifo "$OUT/logs/realtime/plant.log" "${FIFO_NODES[@]}" \
    || fail 'could not move the real-time graph to SCHED_FIFO (see its logs)'
  SCHED_LABEL="SCHED_FIFO (${FIFO_NODES[*]})"
fi
wait_plant "$((60 + ${RT_DURATION%.*} * 2))" realtime || fail 'real-time run failed'
STEAL1="$(python -m nnref.bench.machine steal)"
stop_graph realtime "$OUT/realtime.mcap" \
  || fail 'real-time run did not stop cleanly or its bag is incomplete'
python -m nnref.bench.process_bench realtime --probe "$OUT/probe.txt" \
  --bag "$OUT/realtime.mcap" --controller-log "$OUT/logs/realtime/controller.log" \
  --sched "$SCHED_LABEL" \
  --steal "$(awk "BEGIN{print $STEAL1 - $STEAL0}")" --output "$OUT/rt.json" >/dev/null

echo "[bench] two hosts: the cell on host A, the compensator on host B (lockstep" \
  "${DURATION} s sim, real time ${RT_DURATION} s)"
TWOHOST_FIFO=()
if [[ "$RT_SCHED" == fifo ]]; then
  TWOHOST_FIFO=(--fifo "${NNREF_FIFO_GRAPH[@]}")
fi
python -m nnref.bench.twohost --duration "$DURATION" --rt-duration "$RT_DURATION" \
  --domain "$ROS_DOMAIN_ID" "${TWOHOST_FIFO[@]}" --logs "$OUT/logs/twohost" \
  --output "$OUT/twohost.json" >"$OUT/logs/twohost.txt" 2>&1 \
  || { tail -n 20 "$OUT/logs/twohost.txt" >&2; fail 'two-host run failed'; }
TWOHOST_SKIPPED="$(python -c 'import json, sys; print(json.load(open(sys.argv[1])).get("skipped", ""))' \
  "$OUT/twohost.json")"
[[ -z "$TWOHOST_SKIPPED" ]] || echo "[bench] two hosts: not run: $TWOHOST_SKIPPED" >&2

echo "[bench] recorder throughput: bursts at ${RATES[*]} msg/s, ${BURST_SECONDS} s each"
mkdir -p "$OUT/logs/recorder"
nnref_start recorder "$OUT/logs/recorder/recorder.log" recorder --ros-args \
  --params-file config/recorder.yaml -p "output:=$OUT/recorder.mcap" -p overwrite:=true
rc=0
timeout 300 python -m nnref.bench.burst --rates "${RATES[@]}" --seconds "$BURST_SECONDS" \
  --output "$OUT/sent.json" >"$OUT/logs/recorder/burst.log" 2>&1 || rc=$?
sleep 1
stop_graph recorder || fail 'recorder did not stop cleanly'
((rc == 0)) || fail "burst publisher failed (exit $rc): $OUT/logs/recorder/burst.log"
python -m nnref.bench.process_bench recorder --sent "$OUT/sent.json" \
  --bag "$OUT/recorder.mcap" --output "$OUT/recorder.json" >/dev/null

echo
python -m nnref.bench.report "$OUT" | tee "$OUT/report.md"
