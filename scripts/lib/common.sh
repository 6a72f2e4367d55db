# shellcheck shell=bash
# What every script of scripts/ shares: one-line errors, --help from its own header, and the
# set-up preamble. Sourced right after `set -euo pipefail`, then `nnref_script NAME`.

NNREF_SCRIPT=nnref
NNREF_REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"

# nnref_script NAME: the name that prefixes this script's messages ('[NAME] ...').
nnref_script() {
  NNREF_SCRIPT="$1"
}

# fail MESSAGE...: one line '[NAME] error: MESSAGE' on stderr, exit 2 (a user mistake).
fail() {
  echo "[$NNREF_SCRIPT] error: $*" >&2
  exit 2
}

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

# nnref_usage: print the running script's header, the comment block after its shebang.
nnref_usage() {
  awk 'NR == 1 {next} /^#/ {sub(/^# ?/, ""); print; next} {exit}' "$0"
}

# nnref_prepare: set up (scripts/setup.sh; its output is shown only when it fails), source
# scripts/env.sh and scripts/lib/graph.sh, and change to the repository root.
nnref_prepare() {
  local log
  log="$(mktemp "${TMPDIR:-/tmp}/nnref-setup.XXXXXX")"
  if ! "$NNREF_REPO/scripts/setup.sh" >"$log" 2>&1; then
    cat "$log" >&2
    rm -f "$log"
    fail 'scripts/setup.sh failed (output above)'
  fi
  rm -f "$log"
  # shellcheck source=scripts/env.sh
  source "$NNREF_REPO/scripts/env.sh"
  # shellcheck source=scripts/lib/graph.sh
  source "$NNREF_REPO/scripts/lib/graph.sh"
  cd "$NNREF_REPO" || exit 2
}

# nnref_check_scenario NAME [--cells|--demo]: fail unless NAME is one of the scenarios that
# `python -m nnref.lockstep.spec scenarios` lists (after nnref_prepare).
nnref_check_scenario() {
  local name="$1" names
  shift
  names="$(python -m nnref.lockstep.spec scenarios "$@")"
  grep -qxF -- "$name" <<<"$names" || fail "unknown scenario '$name' ($(paste -sd, - <<<"$names" | sed 's/,/, /g'))"
}
