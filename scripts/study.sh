#!/usr/bin/env bash
# The robustness study: a grid of ROS-free closed-loop runs on Dask distributed, with a verdict
# per condition, one row per run, figures (see the README's "Robustness study").
#
#   scripts/study.sh SPEC.yaml [--output DIR] [--scheduler ADDRESS | --serial] [--workers N]
#                    [--only CONDITION] [--worst N] [--no-figures] [--publish] [--resume]
#                    [--max-runs N]
#
# Sets up on first use (scripts/setup.sh), then runs `ros2 run nnref study` from the
# repository root with every argument. Writes bags/study/<spec name>/ unless --output.
# Ctrl-C or SIGTERM: one line, the finished runs kept (runs.partial.csv, runs.partial.jsonl);
# --resume completes them. A spec of more than --max-runs runs (100000) is refused at once.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
if [[ $# -lt 1 ]]; then
  echo '[study] error: give a study spec, e.g. scripts/study.sh config/studies/robustness.yaml' >&2
  exit 2
fi
"$ROOT/scripts/setup.sh" >"${TMPDIR:-/tmp}/nnref-setup.log" 2>&1 || {
  cat "${TMPDIR:-/tmp}/nnref-setup.log" >&2
  echo '[study] error: scripts/setup.sh failed (output above)' >&2
  exit 2
}
# shellcheck source=scripts/env.sh
source "$ROOT/scripts/env.sh"
# The spec and --output are relative to the caller, the study runs in the repository root.
args=()
prev=''
for arg in "$@"; do
  case "$prev:$arg" in
    --output:*) arg="$(realpath -m -- "$arg")" ;;
    --scheduler:*|--workers:*|--only:*|--worst:*|--max-runs:*) ;;
    *:--output=*) arg="--output=$(realpath -m -- "${arg#--output=}")" ;;
    *:-*) ;;
    *) arg="$(realpath -m -- "$arg")" ;;
  esac
  args+=("$arg")
  prev="$arg"
done
cd "$ROOT"
exec ros2 run nnref study "${args[@]}"
