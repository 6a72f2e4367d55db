#!/usr/bin/env bash
# Start only the neural reference compensator, in front of a running cell (scripts/cell.sh):
# it reads /desired_trajectory and the sensors and publishes /controller/reference_trajectory.
#
#   scripts/compensator.sh [--mode MODE] [--method LAW] [--policy FILE]
#                          [--load STATE.json] [--save STATE.json] [--realtime]
#
# MODE: the compensator's 'mode' parameter; LAW: a compensator law (repetitive, network, paper,
# pi, policy, ... and installed plug-ins); the node refuses an unknown one, naming the choices.
# --policy FILE: the learned policy FILE (scripts/train.sh) as the law (method policy). Runs in the foreground until Ctrl-C or SIGTERM (then it saves the law's state
# if --save). On ROS_DOMAIN_ID (the cell's too): refused with one line when a compensator
# already runs there.
set -euo pipefail
# shellcheck source=scripts/lib/common.sh
source "$(dirname "${BASH_SOURCE[0]}")/lib/common.sh"
nnref_script compensator

args=()
TIMING=lockstep

while (($#)); do
  case "$1" in
    --mode)
      [[ $# -ge 2 ]] || fail '--mode needs a mode'
      args+=(-p "mode:=$2"); shift 2 ;;
    --method)
      [[ $# -ge 2 && -n "$2" ]] || fail '--method needs a law name'
      args+=(-p "method:=$2"); shift 2 ;;
    --policy)
      [[ $# -ge 2 && -f "$2" ]] || fail '--policy needs an existing policy file (scripts/train.sh)'
      args+=(-p method:=policy -p "policy.path:=$(realpath -- "$2")"); shift 2 ;;
    --load)
      [[ $# -ge 2 && -f "$2" ]] || fail "--load needs an existing state file"
      args+=(-p "weights.load_path:=$(realpath -- "$2")"); shift 2 ;;
    --save)
      [[ $# -ge 2 ]] || fail '--save needs a file name'
      args+=(-p "weights.save_path:=$(realpath -m -- "$2")"); shift 2 ;;
    --realtime) TIMING=realtime; shift ;;
    -h|--help) nnref_usage; exit 0 ;;
    *) fail "unknown option '$1' (see --help)" ;;
  esac
done

nnref_prepare
nnref_refuse_running compensator
launch="$(mktemp "${TMPDIR:-/tmp}/nnref-compensator.XXXXXX")"
nnref_graph_args "$launch" --scenario compensated --timing "$TIMING" --start compensator
mapfile -d "" -t words <"$launch"
rm -f "$launch"
# words: compensator, its arguments, the empty field that ends them
exec ros2 run nnref "${words[@]:0:${#words[@]}-1}" "${args[@]}"
