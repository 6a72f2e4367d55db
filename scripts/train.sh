#!/usr/bin/env bash
# Learn a compensator with Gymnasium: train a policy, deploy it into the graph, compare it.
#
# Sets up on first use (scripts/setup.sh). Then
#   1. trains a linear policy (or a small MLP: --hidden) with augmented random search (ARS,
#      numpy only, nnref/gym/ars.py) in the Gymnasium environment nnref/SealedCell-v0 on the
#      uncertain cell, the episodes of an iteration in parallel on a Dask LocalCluster (one
#      worker process per core; --serial: in this process), with a progress bar; saves
#      DIR/policy.json and the learning curve DIR/training.csv;
#   2. deploys it: the lockstep graph of the compensated cell as separate `ros2 run` processes
#      with the compensator's method 'policy' (scripts/demo.sh --scenario compensated
#      --policy DIR/policy.json), recorded to DIR/deploy/compensated.mcap, and checks that the
#      bag equals the environment's rollout of the policy, every step (to 1e-9);
#   3. compares it on the standard suite beside the suite's other methods (the spec written by
#      python -m nnref.gym.cli spec from config/studies/robustness.yaml; the study on Dask;
#      --no-compare skips it): DIR/study/ and the verdict table DIR/study/table.md.
#
#   scripts/train.sh [--iterations N] [--seed S] [--hidden W[,W]] [--randomize suite]
#                    [--episodes N] [--serial | --workers N] [--output DIR] [--no-compare]
#                    [--publish]
#
# DIR defaults to bags/train. --publish (needs the comparison) copies the policy to
# config/policies/uncertain_ars.json, the table into README.md and the figure to
# docs/figures/gym/policy.png. --randomize suite trains with domain randomization over the
# standard suite's random condition instead of the uncertain cell alone; --episodes N makes a
# return the sum of N episodes (of N cells drawn anew each iteration, with --randomize).
set -euo pipefail
# shellcheck source=scripts/lib/common.sh
source "$(dirname "${BASH_SOURCE[0]}")/lib/common.sh"
nnref_script train

OUTPUT=''
COMPARE=1
PUBLISH=0
train_args=()

while (($#)); do
  case "$1" in
    --iterations|--seed|--workers|--episodes)
      [[ $# -ge 2 && "$2" =~ ^[0-9]+$ ]] || fail "$1 needs a whole number"
      train_args+=("$1" "$2"); shift 2 ;;
    --hidden)
      [[ $# -ge 2 && "$2" =~ ^[0-9]+(,[0-9]+)*$ ]] || fail '--hidden needs widths, e.g. 16 or 16,16'
      train_args+=(--hidden "$2"); shift 2 ;;
    --randomize)
      [[ $# -ge 2 && "$2" == suite ]] || fail '--randomize needs suite'
      train_args+=(--randomize suite); shift 2 ;;
    --serial) train_args+=(--serial); shift ;;
    --output)
      [[ $# -ge 2 ]] || fail '--output needs a directory'
      OUTPUT="$(realpath -m -- "$2")"; shift 2 ;;
    --no-compare) COMPARE=0; shift ;;
    --publish) PUBLISH=1; shift ;;
    -h|--help) nnref_usage; exit 0 ;;
    *) fail "unknown option '$1' (see --help)" ;;
  esac
done
((PUBLISH && !COMPARE)) && fail '--publish needs the comparison (no --no-compare)'

nnref_prepare
OUTPUT="${OUTPUT:-$NNREF_REPO/bags/train}"
mkdir -p "$OUTPUT" 2>/dev/null || fail "cannot create output directory $OUTPUT"
POLICY="$OUTPUT/policy.json"

start=$SECONDS
python -m nnref.gym.cli train --output "$OUTPUT" "${train_args[@]}"
echo "[train] training: $((SECONDS - start)) s wall"

"$NNREF_REPO/scripts/demo.sh" --scenario compensated --policy "$POLICY" --duration 5.0 \
  --output "$OUTPUT/deploy" >"$OUTPUT/deploy.log" 2>&1 || {
  tail -n 5 "$OUTPUT/deploy.log" >&2
  fail "the deployment run failed (log: $OUTPUT/deploy.log)"
}
python -m nnref.gym.cli check "$OUTPUT/deploy/compensated.mcap" "$POLICY"

if ((COMPARE)); then
  python -m nnref.gym.cli spec "$POLICY" "$OUTPUT/policy.yaml"
  ros2 run nnref study "$OUTPUT/policy.yaml" --output "$OUTPUT/study" --no-figures \
    >"$OUTPUT/study.table.tmp"
  mv "$OUTPUT/study.table.tmp" "$OUTPUT/study/table.md"
  cat "$OUTPUT/study/table.md"
fi
python -m nnref.gym.cli figure "$OUTPUT"
if ((PUBLISH)); then
  python -m nnref.gym.cli publish "$OUTPUT"
fi
echo "[train] policy $POLICY; deployment bag $OUTPUT/deploy/compensated.mcap;" \
  "$( ((COMPARE)) && echo "comparison $OUTPUT/study/table.md" || echo 'no comparison')"
