#!/usr/bin/env bash
# The nnref demo: sets up on first use (scripts/setup.sh), then runs the paper's main job.
# Placeholder until the demo issue lands: it runs the node graph (`ros2 run nnref graph
# --scenario compensated`) once that exists, and otherwise says so and fails. It never fakes
# output. Arguments are passed on to the graph executable.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$ROOT/scripts/setup.sh"
# shellcheck source=scripts/env.sh
source "$ROOT/scripts/env.sh"
cd "$ROOT"

if python -c 'import importlib.util, sys; sys.exit(importlib.util.find_spec("nnref.nodes.graph") is None)' 2>/dev/null; then
  exec ros2 run nnref graph --scenario compensated "$@"
fi
echo '[demo] error: the demo is not implemented yet (module nnref.nodes.graph does not exist;' \
  'see issues 4 and 6). Nothing was run.' >&2
exit 1
