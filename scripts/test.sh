#!/usr/bin/env bash
# Run the whole nnref test suite: sets up on first use (scripts/setup.sh), then
# `python -m pytest` in the environment of scripts/env.sh. Arguments go to pytest unchanged,
# e.g. `scripts/test.sh -k shim -x`. Exits non-zero on any failure, and also when no test ran.
#
# NNREF_TEST_TIMEOUT (seconds, default 4500) bounds the whole run; pytest-timeout bounds each
# test (see pyproject.toml).
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$ROOT/scripts/setup.sh"
# shellcheck source=scripts/env.sh
source "$ROOT/scripts/env.sh"
cd "$ROOT"

limit="${NNREF_TEST_TIMEOUT:-4500}"
if [[ -t 0 ]]; then
  # Interactive: keep pytest in the terminal's foreground so Ctrl-C reaches it.
  guard=(timeout --foreground "$limit")
else
  guard=(timeout --kill-after=30 "$limit")
fi

rc=0
"${guard[@]}" python -m pytest "$@" || rc=$?
case "$rc" in
  0) ;;
  5) echo '[test] error: pytest collected no tests (exit 5); the suite must never be empty' >&2
     rc=1 ;;
  124|137) echo "[test] error: the test run exceeded NNREF_TEST_TIMEOUT=${limit}s" >&2 ;;
esac
exit "$rc"
