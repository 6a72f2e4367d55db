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
# Processes nnref_stop_all stops after the others: the recorder records what the nodes hand over
# as they exit (each waits until its subscribers have acknowledged what it published).
NNREF_STOPS_LAST=(recorder)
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

# nnref_fifo_graph: set NNREF_FIFO_GRAPH to the graph's real-time priorities, NAME:PRIORITY
# (the plant, the robot, first, then the sealed controller), as the graph spec gives them.
NNREF_FIFO_GRAPH=()
nnref_fifo_graph() {
  mapfile -t NNREF_FIFO_GRAPH < <(python -m nnref.lockstep.spec priorities)
}

# nnref_realtime_fifo PLANT_LOG [NAME:PRIORITY...]: wait (at most 60 s) until the real-time
# plant logging to PLANT_LOG has its subscribers (its 'ready:' line, lockstep.plant.READY_MARK:
# step 0 follows after its start_delay, 1 s for separate processes), then nnref_set_fifo the
# entries (default: nnref_fifo_graph). Start-up (imports, DDS discovery) thus runs on the
# default policy and competes fairly with the processes that stay there (the recorder), and the
# first timed cycle already runs on SCHED_FIFO (moving five processes during it missed its
# command). Warns when the handshake ('handshake:') came before the move was complete. Fails
# when a process died, the plant never got ready or chrt was refused.
nnref_realtime_fifo() {
  local log="$1" i
  shift
  if ((!$#)); then
    nnref_fifo_graph
    set -- "${NNREF_FIFO_GRAPH[@]}"
  fi
  for ((i = 0; i < 1200; i++)); do
    grep -q 'ready:' "$log" 2>/dev/null && break
    nnref_check_alive >/dev/null || return 1
    sleep 0.05
  done
  grep -q 'ready:' "$log" 2>/dev/null || return 1
  nnref_set_fifo "$@" || return 1
  if grep -q 'handshake:' "$log" 2>/dev/null; then
    echo "[$NNREF_SCRIPT] warning: the plant published its handshake step before the graph" \
      'was on SCHED_FIFO: its first cycles ran on the default policy' >&2
  fi
}

# nnref_graph_args FILE SPEC_OPTION...: write to FILE the nodes of the graph and their
# arguments, as `python -m nnref.lockstep.spec launch SPEC_OPTION...` gives them (the one
# place that knows which nodes run, their parameter files, remaps and start counts): per node
# its name and its arguments, each ended by a NUL byte, the node by an empty field. Fails with
# the spec's one-line error.
nnref_graph_args() {
  local file="$1"
  shift
  python -m nnref.lockstep.spec launch "$@" >"$file"
}

# Arguments given to the compensator after its own (e.g. -p method:=policy), by
# nnref_start_graph.
NNREF_COMPENSATOR_ARGS=()

# nnref_graph_nodes SPEC_OPTION...: print the names of the nodes nnref_graph_args would start,
# one a line.
nnref_graph_nodes() {
  local words=() word start=1
  mapfile -d '' -t words < <(python -m nnref.lockstep.spec launch "$@")
  for word in "${words[@]}"; do
    ((start)) && printf '%s\n' "$word"
    start=0
    [[ -n "$word" ]] || start=1
  done
}

# nnref_start_graph LOGDIR SPEC_OPTION... [-- PLANT_ARG...]: start the nodes of
# nnref_graph_args SPEC_OPTION..., in its order (the plant last, with the PLANT_ARGs; the
# compensator with NNREF_COMPENSATOR_ARGS), each with its log LOGDIR/NAME.log; the arguments
# are kept in LOGDIR/graph.args. Run from the repository root. NNREF_GRAPH_SPEC and
# NNREF_GRAPH_LOGS keep the options and LOGDIR for nnref_check_recording.
nnref_start_graph() {
  local logs="$1" spec=() words=() cmd=() word
  shift
  while (($#)) && [[ "$1" != -- ]]; do
    spec+=("$1")
    shift
  done
  (($#)) && shift
  mkdir -p "$logs"
  NNREF_GRAPH_SPEC=("${spec[@]}")
  NNREF_GRAPH_LOGS="$logs"
  nnref_graph_args "$logs/graph.args" "${spec[@]}" || return 2
  mapfile -d '' -t words <"$logs/graph.args"
  for word in "${words[@]}"; do
    if [[ -n "$word" ]]; then
      cmd+=("$word")
      continue
    fi
    [[ "${cmd[0]}" == plant ]] && cmd+=("$@")
    [[ "${cmd[0]}" == compensator ]] && cmd+=("${NNREF_COMPENSATOR_ARGS[@]}")
    nnref_start "${cmd[0]}" "$logs/${cmd[0]}.log" "${cmd[@]}"
    cmd=()
  done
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
      NNREF_WAIT_ERROR="$dead died: $(nnref_death "$(nnref_index "$dead")") (log: $log)"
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

# nnref_death INDEX: why the started process INDEX (it exited) died: 'killed by signal N'
# when a signal ended it (it could say nothing), else its error line (nnref_error_line).
nnref_death() {
  local rc=0
  wait "${NNREF_PIDS[$1]}" 2>/dev/null || rc=$?
  if ((rc > 128)); then
    echo "killed by signal $((rc - 128))"
  else
    nnref_error_line "${NNREF_LOGS[$1]}"
  fi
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

# nnref_stop_batch TIMEOUT INDEX...: SIGINT the started processes INDEX..., wait up to TIMEOUT
# seconds each, SIGKILL what is left. Prints 'name rc' lines; returns 1 if any exit was unclean.
nnref_stop_batch() {
  local timeout="$1" i pid rc status=0 waited
  shift
  for i in "$@"; do
    kill -INT "${NNREF_PIDS[$i]}" 2>/dev/null || true
  done
  for i in "$@"; do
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
  return "$status"
}

# nnref_stop_all [TIMEOUT]: nnref_stop_batch every started process (newest first), those of
# NNREF_STOPS_LAST after the others, and forget them all. Returns 1 if any exit was unclean.
nnref_stop_all() {
  local timeout="${1:-10}" i status=0 first=() last=()
  for ((i = ${#NNREF_PIDS[@]} - 1; i >= 0; i--)); do
    if [[ " ${NNREF_STOPS_LAST[*]} " == *" ${NNREF_NAMES[$i]} "* ]]; then
      last+=("$i")
    else
      first+=("$i")
    fi
  done
  nnref_stop_batch "$timeout" "${first[@]}" || status=1
  nnref_stop_batch "$timeout" "${last[@]}" || status=1
  NNREF_PIDS=()
  NNREF_NAMES=()
  NNREF_LOGS=()
  return "$status"
}

# nnref_check_recording BAG: after a recorded run of nnref_start_graph (its spec options, its
# plant's log): print one line per problem of BAG and fail, or print nothing. A problem: the
# run is void (a second publisher appeared on a plant topic: another graph or a foreign node
# fed it), or a step topic of the graph lacks steps of the plant's run ('TOPIC misses M of N
# steps (first: ...)'); see nnref.analysis.integrity.
nnref_check_recording() {
  local bag="$1" finished steps=0 period=0.005 topics=()
  finished="$(grep -oE 'finished [0-9]+ steps \(t = [0-9.]+ s\)' \
    "$NNREF_GRAPH_LOGS/plant.log" 2>/dev/null | tail -n 1 || true)"
  if [[ -n "$finished" ]]; then
    steps="$(awk '{print $2}' <<<"$finished")"
    ((steps == 0)) || period="$(awk -v n="$steps" '{printf "%.9g", $6 / n}' <<<"$finished")"
  fi
  mapfile -t topics < <(python -m nnref.lockstep.spec steps "${NNREF_GRAPH_SPEC[@]}")
  python -m nnref.analysis.integrity "$bag" "${topics[@]}" --steps "$steps" --period "$period"
}

# --- ROS domains: one graph per domain (issue 19) ------------------------------------------
# Two graphs on one domain answer each other's plants. A run that can have a domain of its own
# takes one (nnref_own_domain: the demo, the benchmark); the cell and the compensator, started
# apart, must share the user's, and refuse to start a node that already runs there
# (nnref_refuse_running).

# The domains nnref_own_domain picks from: 0 is ROS's default, 1-100 and 150-229 are the tests'
# (tests/conftest.py, tests/reliability/processes.py), which take theirs without looking: a run
# that found one of them free could meet a test starting there. Probed NNREF_DOMAIN_BATCH at a
# time. Fast DDS has no domain above 232 (its ports).
NNREF_DOMAIN_FIRST=101
NNREF_DOMAIN_LAST=149
NNREF_DOMAIN_MAX=232
NNREF_DOMAIN_BATCH=8
# Where the reservations of this machine's runs are (nnref_lock_domain).
NNREF_DOMAIN_LOCKS="${NNREF_DOMAIN_LOCKS:-/tmp}"

# nnref_lock_domain DOMAIN: reserve DOMAIN for this script and every process it starts: a
# flock on NNREF_DOMAIN_LOCKS/nnref-domain-DOMAIN.lock through a descriptor they all inherit
# (NNREF_DOMAIN_FD), held until the last of them exits. Fails when another run holds it.
# Without flock(1) (util-linux) nothing is reserved: the look at the graph remains.
nnref_lock_domain() {
  local file="$NNREF_DOMAIN_LOCKS/nnref-domain-$1.lock" fd
  NNREF_DOMAIN_FD=''
  command -v flock >/dev/null || return 0
  [[ -e "$file" ]] || (umask 0 && : >>"$file") 2>/dev/null || true
  # read-only: another user's file works too; stderr quiet for this open only ('exec 2>...'
  # would silence the whole script)
  { exec {fd}<"$file"; } 2>/dev/null || return 1
  if ! flock -n "$fd"; then
    exec {fd}<&-
    return 1
  fi
  NNREF_DOMAIN_FD="$fd"
}

# nnref_refuse_running [NAME...]: fail with one line when a node NAME (default: any nnref node)
# already runs on ROS_DOMAIN_ID (one look at the ROS graph, at most about 5 s).
nnref_refuse_running() {
  local found
  found="$(python -m nnref.nodes.graph.domains running "$@")" \
    || fail 'cannot read the ROS graph (python -m nnref.nodes.graph.domains failed)'
  [[ -z "$found" ]] || fail "$(paste -sd, - <<<"$found" | sed 's/,/, /g') already running on" \
    "ROS domain ${ROS_DOMAIN_ID:-0}: a second graph there would answer its plant (stop it, or" \
    'use another ROS_DOMAIN_ID)'
}

# nnref_own_domain [DOMAIN]: put this run on a ROS domain of its own and export ROS_DOMAIN_ID.
# DOMAIN given (the user's): that one, refused with one line when another run on this machine
# reserved it or an nnref node already runs on it. None: the first free one of
# NNREF_DOMAIN_FIRST..NNREF_DOMAIN_LAST (reserved by no run, no participant seen on it), from a
# place that depends on this process, so that runs started together spread. Reserved until
# the run ends (nnref_lock_domain); NNREF_DOMAIN_NOTE says how it was chosen.
nnref_own_domain() {
  local given="${1:-}" span start i d batch=() fds=() free k fd chosen=''
  if [[ -n "$given" ]]; then
    [[ "$given" =~ ^[0-9]+$ ]] && ((10#$given <= NNREF_DOMAIN_MAX)) \
      || fail "ROS_DOMAIN_ID must be a number from 0 to $NNREF_DOMAIN_MAX, got '$given'"
    nnref_lock_domain "$given" || fail "ROS domain $given is taken by another nnref run on" \
      'this machine (unset ROS_DOMAIN_ID to get a free one)'
    export ROS_DOMAIN_ID="$given"
    nnref_refuse_running
    NNREF_DOMAIN_NOTE="ROS domain $given (ROS_DOMAIN_ID)"
    return 0
  fi
  span=$((NNREF_DOMAIN_LAST - NNREF_DOMAIN_FIRST + 1))
  start=$((($$ + RANDOM) % span))
  for ((i = 0; i < span; i++)); do
    [[ -z "$chosen" ]] || break
    d=$((NNREF_DOMAIN_FIRST + (start + i) % span))
    if nnref_lock_domain "$d"; then
      batch+=("$d")
      fds+=("$NNREF_DOMAIN_FD")
    fi
    ((${#batch[@]} == NNREF_DOMAIN_BATCH || (i == span - 1 && ${#batch[@]}))) || continue
    free="$(python -m nnref.nodes.graph.domains free "${batch[@]}")" \
      || fail 'cannot read the ROS graph (python -m nnref.nodes.graph.domains failed)'
    for k in "${!batch[@]}"; do  # keep the first free one, release the others
      if [[ -z "$chosen" ]] && grep -qx "${batch[$k]}" <<<"$free"; then
        chosen="${batch[$k]}"
        NNREF_DOMAIN_FD="${fds[$k]}"
      else
        fd="${fds[$k]}"
        [[ -z "$fd" ]] || exec {fd}<&-
      fi
    done
    batch=()
    fds=()
  done
  [[ -n "$chosen" ]] || fail "no free ROS domain in $NNREF_DOMAIN_FIRST-$NNREF_DOMAIN_LAST" \
    '(each is reserved or has participants): export ROS_DOMAIN_ID to choose one'
  export ROS_DOMAIN_ID="$chosen"
  NNREF_DOMAIN_NOTE="ROS domain $chosen (free; export ROS_DOMAIN_ID to choose)"
}
