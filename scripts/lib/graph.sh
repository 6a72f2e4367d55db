# shellcheck shell=bash
# Launch-free process management for the nnref graph: start nodes with `ros2 run`, remember
# their PIDs, wait for the plant, stop everything this shell started. Sourced by demo.sh and
# the other scripts after scripts/env.sh; nothing here runs on its own.

NNREF_PIDS=()
NNREF_NAMES=()
NNREF_LOGS=()
# Processes the run itself does not need (issue 16): one that dies after the plant started is
# reaped with a warning and the run goes on (the recorder: the cell keeps running unrecorded).
# NNREF_LOST then holds 'NAME exit RC: ITS ERROR LINE' for the script's final report.
NNREF_OPTIONAL=(recorder)
NNREF_LOST=()
NNREF_DURATION_MAX=1000000  # the plant's 'duration' range is [0, 1e6] s (PlantOptions)

# nnref_duration_ok SECONDS [ZERO_OK]: true when the plant accepts SECONDS as its 'duration':
# a number from one 0.005 s step to NNREF_DURATION_MAX, or 0 (run until stopped) when ZERO_OK
# is 1. The scripts check --duration with it before they start anything.
nnref_duration_ok() {
  [[ "$1" =~ ^[0-9]+([.][0-9]+)?$ ]] || return 1
  if [[ "${2:-0}" == 1 ]] && awk "BEGIN{exit !($1 == 0)}"; then
    return 0
  fi
  awk "BEGIN{exit !($1 >= 0.005 && $1 <= $NNREF_DURATION_MAX)}"
}

# nnref_spawn NAME LOG COMMAND...: start COMMAND in the background, output to LOG, and remember
# it for nnref_stop_all.
nnref_spawn() {
  local name="$1" log="$2"
  shift 2
  "$@" </dev/null >"$log" 2>&1 &
  NNREF_PIDS+=("$!")
  NNREF_NAMES+=("$name")
  NNREF_LOGS+=("$log")
}

# nnref_start NAME LOG EXECUTABLE [ARGS...]: nnref_spawn of `ros2 run nnref EXECUTABLE ARGS...`.
nnref_start() {
  local name="$1" log="$2"
  shift 2
  nnref_spawn "$name" "$log" ros2 run nnref "$@"
}

# nnref_fifo_available: true when this shell may put processes under SCHED_FIFO (CAP_SYS_NICE).
nnref_fifo_available() {
  command -v chrt >/dev/null 2>&1 && chrt -f 1 true 2>/dev/null
}

# nnref_set_fifo NAME:PRIORITY...: move every thread of the running processes NAME to the
# real-time policy SCHED_FIFO at PRIORITY (chrt -a); names this shell did not start are skipped.
nnref_set_fifo() {
  local entry name prio i
  for entry in "$@"; do
    name="${entry%%:*}" prio="${entry#*:}"
    i="$(nnref_index "$name")" || continue
    chrt -a -f -p "$prio" "${NNREF_PIDS[$i]}" >/dev/null || return 1
  done
}

# The graph's real-time priorities: the plant (the robot) first, then the sealed controller.
NNREF_FIFO_GRAPH=(plant:80 controller:70 compensator:60 trajectory:60)

# nnref_realtime_fifo PLANT_LOG [NAME:PRIORITY...]: wait (at most 60 s) until the real-time
# plant logging to PLANT_LOG publishes its handshake step, then nnref_set_fifo the entries
# (default NNREF_FIFO_GRAPH). Start-up (imports, DDS discovery) thus runs on the default policy
# and competes fairly with the processes that stay there (the recorder). Fails when a process
# died, the handshake never came or chrt was refused.
nnref_realtime_fifo() {
  local log="$1" i
  shift
  (($#)) || set -- "${NNREF_FIFO_GRAPH[@]}"
  for ((i = 0; i < 1200; i++)); do
    grep -q 'handshake:' "$log" 2>/dev/null && break
    nnref_check_alive >/dev/null || return 1
    sleep 0.05
  done
  grep -q 'handshake:' "$log" 2>/dev/null || return 1
  nnref_set_fifo "$@"
}

# nnref_node_args NODE SCENARIO: the --ros-args of NODE for SCENARIO (node file + overlays).
nnref_node_args() {
  local node="$1" scenario="$2" root="$3"
  local args=(--ros-args --params-file "$root/config/$node.yaml")
  case "$scenario" in
    nominal|uncertain|unknown_model) args+=(--params-file "$root/config/scenarios/$scenario.yaml") ;;
    compensated) args+=(--params-file "$root/config/scenarios/uncertain.yaml"
                        --params-file "$root/config/scenarios/compensated.yaml") ;;
    unknown_model_compensated) args+=(--params-file "$root/config/scenarios/unknown_model.yaml"
                                      --params-file "$root/config/scenarios/compensated.yaml") ;;
    *) echo "unknown scenario $scenario" >&2; return 2 ;;
  esac
  printf '%s\n' "${args[@]}"
}

# nnref_start_scenario SCENARIO TIMING LOGDIR BAG EXTRA [PLANT_ARGS...]: the graph of SCENARIO
# as separate processes: recorder (to BAG; none when BAG is empty), controller, compensator (compensated only), trajectory
# (remapped onto the controller's reference when there is no compensator), then the plant, which
# in lockstep waits for every /joint_states subscriber (EXTRA more than the graph's own) and then
# 1 s for the other endpoints to match. Run from the repository root.
nnref_start_scenario() {
  local scenario="$1" timing="$2" logs="$3" bag="$4" extra="$5" subscribers=3 node
  local args=()
  shift 5
  mkdir -p "$logs"
  if [[ -n "$bag" ]]; then
    nnref_start recorder "$logs/recorder.log" recorder --ros-args \
      --params-file config/recorder.yaml -p "output:=$bag" -p overwrite:=true
  else
    subscribers=2
  fi
  for node in controller compensator trajectory; do
    if [[ "$node" == compensator && "$scenario" != *compensated ]]; then
      continue
    fi
    mapfile -t args < <(nnref_node_args "$node" "$scenario" "$PWD")
    args+=(-p "timing:=$timing")
    if [[ "$node" == trajectory && "$scenario" != *compensated ]]; then
      args+=(-r /desired_trajectory:=/controller/reference_trajectory)
    fi
    nnref_start "$node" "$logs/$node.log" "$node" "${args[@]}"
  done
  [[ "$scenario" == *compensated ]] && subscribers=$((subscribers + 1))
  mapfile -t args < <(nnref_node_args plant "$scenario" "$PWD")
  nnref_start plant "$logs/plant.log" plant "${args[@]}" -p "timing:=$timing" \
    -p "lockstep.wait_for_subscribers:=$((subscribers + extra))" -p start_delay:=1.0 "$@"
}

# nnref_error_line LOG: the line of LOG that says why its process failed: the last line that
# reports an error, else the last non-empty line (a node's one-line start-up error); without
# the '[ERROR] [time] [node]: ' prefix of ROS log lines.
nnref_error_line() {
  local line
  line="$(grep -E '\[(ERROR|FATAL)\]|[Ee]rror: ' "$1" 2>/dev/null | tail -n 1)"
  [[ -n "$line" ]] || line="$(grep -v '^[[:space:]]*$' "$1" 2>/dev/null | tail -n 1)"
  line="$(sed -E 's/^\[[A-Z]+\] \[[0-9.]+\] \[[^]]*\]: //' <<<"$line")"
  printf '%s\n' "${line:-(nothing in $1)}"
}

# nnref_lose_optional NAME: when NAME is in NNREF_OPTIONAL and the plant has started stepping,
# reap it, warn with its error line, note it in NNREF_LOST and forget it; else fail.
nnref_lose_optional() {
  local name="$1" i rc=0 line
  [[ " ${NNREF_OPTIONAL[*]} " == *" $name "* ]] || return 1
  grep -q 'starting:' "${NNREF_LOGS[$(nnref_index plant)]}" 2>/dev/null || return 1
  i="$(nnref_index "$name")"
  wait "${NNREF_PIDS[$i]}" 2>/dev/null || rc=$?
  line="$(nnref_error_line "${NNREF_LOGS[$i]}")"
  NNREF_LOST+=("$name exit $rc: $line")
  printf '\n[%s] warning: %s exited (status %s) during the run: %s; the run goes on without it\n' \
    "$(basename "$0" .sh)" "$name" "$rc" "$line" >&2
  NNREF_PIDS=("${NNREF_PIDS[@]:0:i}" "${NNREF_PIDS[@]:i+1}")
  NNREF_NAMES=("${NNREF_NAMES[@]:0:i}" "${NNREF_NAMES[@]:i+1}")
  NNREF_LOGS=("${NNREF_LOGS[@]:0:i}" "${NNREF_LOGS[@]:i+1}")
}

# nnref_wait_plant LIMIT [HOOK]: wait at most LIMIT s for the plant to exit, calling
# `HOOK ELAPSED_S` every 0.2 s. Returns 0 with NNREF_PLANT_RC = the plant's exit status, or 1
# with NNREF_WAIT_ERROR set (and NNREF_WAIT_DEAD naming the process) when another process
# died or the time ran out. An optional process (NNREF_OPTIONAL) that dies once the plant is
# stepping only warns (nnref_lose_optional).
nnref_wait_plant() {
  local limit="$1" hook="${2:-}" pid dead log start=$SECONDS
  NNREF_PLANT_RC=0
  NNREF_WAIT_ERROR=''
  NNREF_WAIT_DEAD=''
  pid="${NNREF_PIDS[$(nnref_index plant)]}"
  while kill -0 "$pid" 2>/dev/null; do
    if [[ -n "$hook" ]]; then
      "$hook" $((SECONDS - start))
    fi
    if ! dead="$(nnref_check_alive)" && [[ "$dead" != plant ]]; then
      nnref_lose_optional "$dead" && continue
      log="${NNREF_LOGS[$(nnref_index "$dead")]}"
      NNREF_WAIT_DEAD="$dead"
      NNREF_WAIT_ERROR="$dead died: $(nnref_error_line "$log") (log: $log)"
      return 1
    fi
    if ((SECONDS - start > limit)); then
      NNREF_WAIT_ERROR="the run did not finish within $limit s"
      return 1
    fi
    sleep 0.2
  done
  wait "$pid" || NNREF_PLANT_RC=$?
  return 0
}

# nnref_index NAME: the index of a started process, or nothing.
nnref_index() {
  local i
  for i in "${!NNREF_NAMES[@]}"; do
    [[ "${NNREF_NAMES[$i]}" == "$1" ]] && { echo "$i"; return 0; }
  done
  return 1
}

# nnref_check_alive: fail naming the first started process that already exited (and its log).
nnref_check_alive() {
  local i
  for i in "${!NNREF_PIDS[@]}"; do
    if ! kill -0 "${NNREF_PIDS[$i]}" 2>/dev/null; then
      echo "${NNREF_NAMES[$i]}"
      return 1
    fi
  done
  return 0
}

# nnref_stop_all [TIMEOUT]: SIGINT every started process (newest first), wait up to TIMEOUT
# seconds each, SIGKILL what is left. Prints 'name rc' lines; returns 1 if any exit was unclean.
nnref_stop_all() {
  local timeout="${1:-10}" i pid rc status=0 waited
  for ((i = ${#NNREF_PIDS[@]} - 1; i >= 0; i--)); do
    pid="${NNREF_PIDS[$i]}"
    kill -INT "$pid" 2>/dev/null || true
  done
  for ((i = ${#NNREF_PIDS[@]} - 1; i >= 0; i--)); do
    pid="${NNREF_PIDS[$i]}"
    waited=0
    while kill -0 "$pid" 2>/dev/null && ((waited < timeout * 10)); do
      sleep 0.1
      waited=$((waited + 1))
    done
    if kill -0 "$pid" 2>/dev/null; then
      kill -USR1 "$pid" 2>/dev/null || true  # the node's Python stacks go to its log
      sleep 0.5
      kill -KILL "$pid" 2>/dev/null || true
      echo "${NNREF_NAMES[$i]} killed"
      status=1
    fi
    rc=0
    wait "$pid" 2>/dev/null || rc=$?
    # 130: SIGINT delivered before rclpy installed its handler; still a clean stop.
    if [[ "$rc" != 0 && "$rc" != 130 ]]; then
      echo "${NNREF_NAMES[$i]} exit $rc: $(nnref_error_line "${NNREF_LOGS[$i]}") (log: ${NNREF_LOGS[$i]})"
      status=1
    fi
  done
  NNREF_PIDS=()
  NNREF_NAMES=()
  NNREF_LOGS=()
  return "$status"
}
