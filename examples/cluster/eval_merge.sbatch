#!/usr/bin/env bash
# After every eval.sbatch task: join the slices $EVAL_DIR/slice-0 ... into $EVAL_DIR/all
# (php eval --merge: one summary from the route records) and check that it holds every route.
#SBATCH --job-name=php-eval-merge
#SBATCH --cpus-per-task=1
#SBATCH --mem-per-cpu=2G
#SBATCH --time=00:20:00
set -euo pipefail
export CLUSTER_DIR=${CLUSTER_DIR:-${SLURM_SUBMIT_DIR:-$PWD}/examples/cluster} # sbatch runs a copy of this file
# shellcheck source=common.sh
. "$CLUSTER_DIR/common.sh"

positive NUM_SLICES
slices=()
for ((i = 0; i < NUM_SLICES; i++)); do
  [[ -f $EVAL_DIR/slice-$i/run.json ]] ||
    die "$EVAL_DIR/slice-$i is missing: did eval slice $i fail? (logs: $OUT/logs)"
  slices+=("$EVAL_DIR/slice-$i")
done
range=$(suite_range)
read -r lo hi <<<"$range"
say "eval merge: ${#slices[@]} slices -> $EVAL_DIR/all"
line=$(php eval --merge "${slices[@]}" --overwrite -o "$EVAL_DIR/all")
echo "$line"
routes=$("$PHP_PYTHON" -c 'import json, sys; print(json.loads(sys.argv[1])["routes"])' "$line")
((routes == hi - lo)) ||
  die "$EVAL_DIR/all holds $routes routes, not the $((hi - lo)) of routes $lo:$hi: a slice is unfinished or holds other routes"
