# shellcheck shell=bash
# Launch-free process management for the nnref graph: start nodes with `ros2 run`, remember
# their PIDs, wait for the plant, stop everything this shell started. Sourced by demo.sh and
# the other scripts after scripts/env.sh; nothing here runs on its own.

NNREF_PIDS=()
NNREF_NAMES=()
NNREF_LOGS=()

# nnref_start NAME LOG EXECUTABLE [ARGS...]: start `ros2 run nnref EXECUTABLE ARGS...` in the
# background, output to LOG.
nnref_start() {
  local name="$1" log="$2"
  shift 2
  ros2 run nnref "$@" </dev/null >"$log" 2>&1 &
  NNREF_PIDS+=("$!")
  NNREF_NAMES+=("$name")
  NNREF_LOGS+=("$log")
}

# nnref_node_args NODE SCENARIO: the --ros-args of NODE for SCENARIO (node file + overlays).
nnref_node_args() {
  local node="$1" scenario="$2" root="$3"
  local args=(--ros-args --params-file "$root/config/$node.yaml")
  case "$scenario" in
    nominal) args+=(--params-file "$root/config/scenarios/nominal.yaml") ;;
    uncertain) args+=(--params-file "$root/config/scenarios/uncertain.yaml") ;;
    compensated) args+=(--params-file "$root/config/scenarios/uncertain.yaml"
                        --params-file "$root/config/scenarios/compensated.yaml") ;;
    *) echo "unknown scenario $scenario" >&2; return 2 ;;
  esac
  printf '%s\n' "${args[@]}"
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
      echo "${NNREF_NAMES[$i]} exit $rc (log: ${NNREF_LOGS[$i]})"
      status=1
    fi
  done
  NNREF_PIDS=()
  NNREF_NAMES=()
  NNREF_LOGS=()
  return "$status"
}
