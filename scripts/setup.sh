#!/usr/bin/env bash
# Set up nnref on this machine (idempotent; safe to run any number of times).
#
#   1. pick a Python 3.10-3.13 and create .venv (only if missing or the mode changed);
#   2. install the pinned requirements.txt (only when it changed: a hash stamp in .venv);
#   3. colcon build the workspace ros2_ws/ (--symlink-install, so edits in src/ need no rebuild).
#
# Two modes, never mixed:
#   wheels  (default): ROS 2 Jazzy comes from the PyPI ros-jazzy-* wheels inside .venv.
#   system  (ROS_DISTRO=jazzy sourced before running this): the venv is made with
#           --system-site-packages from the ROS python, and the requirement lines tagged `# ros`
#           (and `# colcon` when the system has colcon) are skipped.
# Environment: PYTHON=/path/to/python3.x overrides the interpreter choice (wheels mode).
#
# `scripts/setup.sh --check` changes nothing: exits 0 when .venv is set up for this mode with
# the current requirements.txt (so a run would not reinstall), 1 otherwise.
set -euo pipefail

CHECK=0
case "${1:-}" in
  '') ;;
  --check) CHECK=1 ;;
  *) echo "usage: scripts/setup.sh [--check]" >&2; exit 2 ;;
esac

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="$ROOT/.venv"
REQ="$ROOT/requirements.txt"
WS="$ROOT/ros2_ws"

log() { echo "[setup] $*" >&2; }
die() { echo "[setup] error: $*" >&2; exit 1; }

# One setup at a time: scripts started together (cell.sh and compensator.sh, say) would
# otherwise install into .venv and colcon-build ros2_ws/ concurrently.
if ((!CHECK)) && command -v flock >/dev/null 2>&1; then
  exec 9>"$ROOT/.setup.lock"
  flock 9
fi

# --- mode -------------------------------------------------------------------------------------
if [[ -n "${ROS_DISTRO:-}" ]]; then
  [[ "$ROS_DISTRO" == jazzy ]] || die "ROS_DISTRO=$ROS_DISTRO is sourced; nnref needs jazzy" \
    "(open a shell without it to use the PyPI wheels, or source ROS 2 Jazzy)"
  MODE=system
else
  MODE=wheels
fi

# --- python -----------------------------------------------------------------------------------
py_ok() {
  "$1" -c 'import sys; sys.exit(0 if (3, 10) <= sys.version_info[:2] <= (3, 13) else 1)' \
    >/dev/null 2>&1
}
pick_python() {
  local cand
  if [[ -n "${PYTHON:-}" ]]; then
    py_ok "$PYTHON" || die "PYTHON=$PYTHON is not a Python 3.10-3.13"
    echo "$PYTHON"; return
  fi
  if [[ "$MODE" == system ]]; then
    # The ROS install was built for the system python3; rclpy must import with it.
    cand="$(command -v python3 || true)"
    [[ -n "$cand" ]] || die 'no python3 on PATH'
    "$cand" -c 'import rclpy' >/dev/null 2>&1 \
      || die "ROS_DISTRO=jazzy is set but '$cand -c \"import rclpy\"' fails; source" \
        '/opt/ros/jazzy/setup.bash properly, or unset ROS_DISTRO to use the PyPI wheels'
    echo "$cand"; return
  fi
  for cand in python3.12 python3.11 python3.13 python3.10 python3; do
    if command -v "$cand" >/dev/null 2>&1 && py_ok "$(command -v "$cand")"; then
      command -v "$cand"; return
    fi
  done
  die 'need Python 3.10-3.13 (none found on PATH; set PYTHON=/path/to/python3.x)'
}

PY="$(pick_python)"
PYVER="$("$PY" -c 'import sys; print("%d.%d" % sys.version_info[:2])')"

# --- venv -------------------------------------------------------------------------------------
MODE_FILE="$VENV/.nnref-mode"
WANT_MODE="$MODE python$PYVER"
if [[ -x "$VENV/bin/python" && -f "$MODE_FILE" && "$(cat "$MODE_FILE")" == "$WANT_MODE" ]]; then
  :
elif [[ "$CHECK" == 1 ]]; then
  log "check: .venv missing or set up for another mode (want: $WANT_MODE)"
  exit 1
else
  if [[ -e "$VENV" ]]; then
    log "recreating .venv (was: $(cat "$MODE_FILE" 2>/dev/null || echo unknown); want: $WANT_MODE)"
    rm -rf "$VENV" "$WS/build" "$WS/install"
  fi
  log "creating .venv with $PY (python$PYVER, mode $MODE)"
  if [[ "$MODE" == system ]]; then
    "$PY" -m venv --system-site-packages "$VENV"
  else
    "$PY" -m venv "$VENV"
  fi
  echo "$WANT_MODE" >"$MODE_FILE"
fi
VPY="$VENV/bin/python"

# --- requirements -----------------------------------------------------------------------------
SKIP_TAGS=''
if [[ "$MODE" == system ]]; then
  SKIP_TAGS='ros'
  if "$PY" -c 'import colcon_core, colcon_ros' >/dev/null 2>&1; then
    SKIP_TAGS='ros colcon'
  fi
fi
FILTERED="$VENV/.nnref-requirements.txt"
FILTERED_NEW="$(awk -v skip="$SKIP_TAGS" '
  BEGIN { n = split(skip, t, " "); for (i = 1; i <= n; i++) drop["# " t[i]] = 1 }
  {
    tag = $0; sub(/^[^#]*/, "", tag); sub(/[ \t]+$/, "", tag)
    if (!(tag in drop)) print
  }' "$REQ")"
if [[ "$MODE" == system ]]; then
  # Keep the system numpy: the sourced ROS's message modules are compiled against it.
  SYS_NUMPY="$("$PY" -c 'import numpy; print(numpy.__version__)' 2>/dev/null || true)"
  if [[ -n "$SYS_NUMPY" ]]; then
    FILTERED_NEW="$FILTERED_NEW"$'\n'"# system numpy kept for the sourced ROS"$'\n'"numpy==$SYS_NUMPY"
  fi
fi

STAMP="$VENV/.nnref-requirements.sha256"
HASH="$(printf '%s\n' "$FILTERED_NEW" | cat - "$MODE_FILE" | sha256sum | cut -d' ' -f1)"
if [[ -f "$STAMP" && "$(cat "$STAMP")" == "$HASH" ]]; then
  log 'requirements up to date'
  [[ "$CHECK" == 1 ]] && exit 0
elif [[ "$CHECK" == 1 ]]; then
  log 'check: requirements.txt changed since the last install'
  exit 1
else
  printf '%s\n' "$FILTERED_NEW" >"$FILTERED"
  log 'installing pinned requirements (only happens when requirements.txt changes)'
  export PIP_DISABLE_PIP_VERSION_CHECK=1 PIP_NO_INPUT=1
  PIP_LOG="$VENV/.nnref-pip-install.txt"
  if ! "$VPY" -m pip install --timeout 60 --retries 3 -r "$FILTERED" >"$PIP_LOG" 2>&1; then
    tail -n 40 "$PIP_LOG" >&2
    die "pip install failed (full log: $PIP_LOG)"
  fi
  echo "$HASH" >"$STAMP"
fi

# --- colcon build -----------------------------------------------------------------------------
[[ -L "$WS/src" ]] || die "$WS/src must be a symlink to ../src"
# Build against a clean environment: keep this workspace's own install tree and the venv out of
# the prefix chain (install/setup.bash would otherwise try to source them as underlays).
clean_path() {
  local out='' p
  local IFS=:
  for p in $1; do
    [[ -z "$p" || "$p" == "$ROOT"/* ]] && continue
    out="${out:+$out:}$p"
  done
  echo "$out"
}
AMENT_PREFIX_PATH="$(clean_path "${AMENT_PREFIX_PATH:-}")"
COLCON_PREFIX_PATH="$(clean_path "${COLCON_PREFIX_PATH:-}")"
CMAKE_PREFIX_PATH="$(clean_path "${CMAKE_PREFIX_PATH:-}")"
PYTHONPATH="$(clean_path "${PYTHONPATH:-}")"
for v in AMENT_PREFIX_PATH COLCON_PREFIX_PATH CMAKE_PREFIX_PATH PYTHONPATH; do
  if [[ -n "${!v}" ]]; then export "${v?}"; else unset "$v"; fi
done
unset _ROS_WHEELS_BOOTSTRAP_COMPLETE

# colcon runs on the venv's python even where colcon comes from the system (sourced ROS mode), so
# the installed executables' shebangs point at .venv/bin/python and see every requirement.
"$VPY" -c 'import colcon_core, colcon_ros' >/dev/null 2>&1 \
  || die "colcon (colcon-core, colcon-ros) is not importable by $VPY"
COLCON=("$VPY" -c 'import sys; from colcon_core.command import main; sys.exit(main())')
BUILD_LOG="$WS/log/nnref-setup-build.txt"
mkdir -p "$WS/log"
colcon_build() {
  (cd "$WS" && PATH="$VENV/bin:$PATH" timeout 300 "${COLCON[@]}" build --symlink-install \
    --event-handlers console_cohesion+ >"$BUILD_LOG" 2>&1)
}
# --symlink-install leaves dangling links behind when a source file is removed or renamed, which
# breaks the next build: drop them first, and if the build still fails, rebuild from scratch once.
for d in "$WS/build" "$WS/install"; do
  [[ -d "$d" ]] && find "$d" -xtype l -delete
done
log 'colcon build (ros2_ws, --symlink-install)'
if ! colcon_build; then
  log 'colcon build failed; retrying once from a clean build/ and install/'
  rm -rf "$WS/build" "$WS/install"
  if ! colcon_build; then
    cat "$BUILD_LOG" >&2
    die "colcon build failed (log above, also in $BUILD_LOG)"
  fi
fi
log "ready: source scripts/env.sh"
