#!/usr/bin/env bash
# After every gen_data.sbatch task: merge the parts $OUT/part-0 ... into $OUT/raw, then label
# it into $OUT/labelled. The merged raw dataset is labelled, not each part: a labelled
# dataset merged from labelled parts names no raw dataset, and php train cannot read it.
#SBATCH --job-name=php-merge
#SBATCH --cpus-per-task=4
#SBATCH --mem-per-cpu=2G
#SBATCH --time=01:00:00
set -euo pipefail
export CLUSTER_DIR=${CLUSTER_DIR:-${SLURM_SUBMIT_DIR:-$PWD}/examples/cluster} # sbatch runs a copy of this file
# shellcheck source=common.sh
. "$CLUSTER_DIR/common.sh"

positive NUM_SHARDS
parts=()
for ((i = 0; i < NUM_SHARDS; i++)); do
  [[ -f $OUT/part-$i/meta/info.json ]] ||
    die "$OUT/part-$i is missing or unfinished: did gen-data shard $i fail? (logs: $OUT/logs)"
  parts+=("$OUT/part-$i")
done
say "merge: ${#parts[@]} parts -> $OUT/raw"
php merge "${parts[@]}" --overwrite -o "$OUT/raw"
read -r -a extra <<<"$LABEL_ARGS"
say "label: $OUT/raw -> $OUT/labelled"
php label "$OUT/raw" --workers "$WORKERS" "${extra[@]}" --overwrite -o "$OUT/labelled"
