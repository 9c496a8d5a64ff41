#!/usr/bin/env bash
# One slice of a php eval run: array task I drives slice I of NUM_SLICES near-equal slices of
# the suite's routes (ROUTES, else all of them) into $EVAL_DIR/slice-I. submit.sh eval
# submits it, with eval_merge.sbatch after it; a task requeued or run again skips the routes
# it finished (--resume). For the php agent on a GPU add --gpus=1 (EVAL_SBATCH).
#SBATCH --job-name=php-eval
#SBATCH --array=0-7
#SBATCH --cpus-per-task=2
#SBATCH --mem-per-cpu=2G
#SBATCH --time=02:00:00
#SBATCH --requeue
set -euo pipefail
export CLUSTER_DIR=${CLUSTER_DIR:-${SLURM_SUBMIT_DIR:-$PWD}/examples/cluster} # sbatch runs a copy of this file
# shellcheck source=common.sh
. "$CLUSTER_DIR/common.sh"

positive NUM_SLICES
index=$(array_index "$NUM_SLICES")
range=$(suite_range)
read -r lo hi <<<"$range"
slice=$(slice_of "$index" "$NUM_SLICES" "$lo" "$hi")
args=(--agent "$AGENT" --suite "$SUITE" --routes "$slice" --workers "$WORKERS")
[[ -z $CHECKPOINT ]] || args+=(--checkpoint "$CHECKPOINT")
read -r -a extra <<<"$EVAL_ARGS"
say "eval: $AGENT on $SUITE, routes $slice (slice $index of $NUM_SLICES) -> $EVAL_DIR/slice-$index"
php eval "${args[@]}" "${extra[@]}" --resume -o "$EVAL_DIR/slice-$index"
