# shellcheck shell=bash
# Source me (bash): `source scripts/env.sh` after scripts/setup.sh.
#
# Sets up this shell for nnref: activates .venv, sources ros2_ws/install/setup.bash, makes the
# PyPI ROS wheels usable (AMENT_PREFIX_PATH includes the venv prefix, where their ament index and
# .msg files live; LD_LIBRARY_PATH holds their libraries) and puts the minimal `ros2` shim on PATH
# only when no real ros2cli is found. Child processes (node executables started by tests or by
# `ros2 run`) inherit all of it.

if [[ "${BASH_SOURCE[0]}" == "$0" ]]; then
  echo "scripts/env.sh must be sourced: source scripts/env.sh" >&2
  exit 1
fi

_nnref_env() {
  local root venv mode
  root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
  venv="$root/.venv"
  if [[ ! -x "$venv/bin/python" || ! -f "$root/ros2_ws/install/setup.bash" ]]; then
    echo "[env] nnref is not set up yet: run scripts/setup.sh first" >&2
    return 1
  fi
  mode="$(cut -d' ' -f1 "$venv/.nnref-mode" 2>/dev/null)"
  if [[ "$mode" == system && "${ROS_DISTRO:-}" != jazzy ]]; then
    echo "[env] .venv was set up against a sourced ROS 2 Jazzy: source it first" >&2
    return 1
  fi
  if [[ "$mode" == wheels && -n "${ROS_DISTRO:-}" ]]; then
    echo "[env] ROS_DISTRO=$ROS_DISTRO is sourced but .venv uses the PyPI wheels; rerun" \
      "scripts/setup.sh in this shell (it switches to the sourced ROS) or open a clean shell" >&2
    return 1
  fi

  # shellcheck disable=SC1091
  VIRTUAL_ENV_DISABLE_PROMPT="${VIRTUAL_ENV_DISABLE_PROMPT:-1}" source "$venv/bin/activate"

  if [[ "$mode" == wheels ]]; then
    # The wheels' .pth re-executes python once to set LD_LIBRARY_PATH; doing it here instead
    # makes every process (and subprocess) of this shell start directly with the right libraries.
    local py_site libs d
    py_site="$("$venv/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])' \
      2>/dev/null)"
    libs="$venv/lib"
    for d in "$py_site"/ros_*.libs; do
      [[ -d "$d" ]] && libs="$libs:$d"
    done
    export LD_LIBRARY_PATH="$libs${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
    export _ROS_WHEELS_BOOTSTRAP_COMPLETE=1
    export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
  fi

  # The workspace overlay (COLCON_CURRENT_PREFIX et al. are set by it).
  # shellcheck disable=SC1091
  source "$root/ros2_ws/install/setup.bash"

  if [[ "$mode" == wheels ]]; then
    case ":${AMENT_PREFIX_PATH:-}:" in
      *":$venv:"*) ;;
      *) export AMENT_PREFIX_PATH="${AMENT_PREFIX_PATH:+$AMENT_PREFIX_PATH:}$venv" ;;
    esac
  fi

  # The minimal ros2 shim, only where no real ros2cli exists.
  local real
  real="$(type -P ros2 2>/dev/null || true)"
  if [[ -n "$real" ]] && grep -q nnref-ros2-shim "$real" 2>/dev/null; then
    real=''
  fi
  if [[ -z "$real" ]]; then
    case ":$PATH:" in
      *":$root/scripts/bin:"*) ;;
      *) export PATH="$root/scripts/bin:$PATH" ;;
    esac
  fi
  export NNREF_ROOT="$root"
  hash -r
}

# venv's activate and colcon's setup.bash are not `set -u` clean: relax nounset while they run.
case $- in *u*) _nnref_env_u=1 ;; *) _nnref_env_u=0 ;; esac
set +u
if _nnref_env; then _nnref_env_rc=0; else _nnref_env_rc=1; fi
[[ "$_nnref_env_u" == 1 ]] && set -u
unset -f _nnref_env
unset _nnref_env_u
if [[ "$_nnref_env_rc" != 0 ]]; then
  unset _nnref_env_rc
  return 1
fi
unset _nnref_env_rc
