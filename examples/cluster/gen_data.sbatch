#!/usr/bin/env bash
# One shard of a php gen-data work plan: array task I simulates the episodes i of the plan
# with i % NUM_SHARDS == I into $OUT/part-I. submit.sh gen-data submits it, with
# merge_label.sbatch after it; a task requeued or run again continues its part (--resume).
#SBATCH --job-name=php-gen
#SBATCH --array=0-7
#SBATCH --cpus-per-task=4
#SBATCH --mem-per-cpu=2G
#SBATCH --time=02:00:00
#SBATCH --requeue
set -euo pipefail
export CLUSTER_DIR=${CLUSTER_DIR:-${SLURM_SUBMIT_DIR:-$PWD}/examples/cluster} # sbatch runs a copy of this file
# shellcheck source=common.sh
. "$CLUSTER_DIR/common.sh"

positive NUM_SHARDS
index=$(array_index "$NUM_SHARDS")
args=(--episodes "$EPISODES" --frames "$FRAMES" --seed "$SEED" --workers "$WORKERS"
  --num-shards "$NUM_SHARDS" --shard-index "$index")
[[ -z $TOWNS ]] || args+=(--towns "$TOWNS")
read -r -a extra <<<"$GEN_ARGS"
say "gen-data: shard $index of $NUM_SHARDS -> $OUT/part-$index"
php gen-data "${args[@]}" "${extra[@]}" --resume -o "$OUT/part-$index"
