#!/usr/bin/env bash
# Submit a stage of the php pipeline to SLURM, or run it here with --local.
#
#   bash examples/cluster/submit.sh [--local] gen-data|eval|train|all
#
# gen-data: the gen_data.sbatch array (one task per shard), then merge_label.sbatch after it
#           (--dependency=afterok: it starts only when every shard succeeded).
# eval:     the eval.sbatch array (one task per route slice), then eval_merge.sbatch after it.
# train:    train.sbatch, torchrun across the nodes it asks for.
# all:      gen-data, then train on its labelled set, then eval (the php agent with the
#           trained best.pt unless CHECKPOINT is set), each stage after the one before.
# Settings are environment variables (common.sh, README.md). Logs go to $OUT/logs. Prints
# the id of the last job it submitted, so that stages chain: AFTER=$(submit.sh gen-data) submit.sh train
#
# --local: no SLURM. The array indices (two by default) run here one after the other (all at
# once with LOCAL_PARALLEL=1), then the merge; train runs torchrun --nnodes 1
# --nproc-per-node 2 on the CPU. A stage that fails stops the run (exit 1) and is named.
set -euo pipefail
CLUSTER_DIR=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
export CLUSTER_DIR

usage() { sed -n '2,/^set -euo/p' "${BASH_SOURCE[0]}" | sed '$d; s/^# \{0,1\}//'; }
stage='' local_mode=0
for arg in "$@"; do
  case $arg in
    --local) local_mode=1 ;;
    -h | --help) usage && exit 0 ;;
    gen-data | eval | train | all) stage=$arg ;;
    *) usage >&2 && printf 'cluster: error: unknown argument %s\n' "$arg" >&2 && exit 2 ;;
  esac
done
[[ -n $stage ]] || { usage >&2 && printf 'cluster: error: name a stage\n' >&2 && exit 2; }
export CLUSTER_LOCAL=$local_mode
# shellcheck source=common.sh
. "$CLUSTER_DIR/common.sh"
# What every job must agree on is fixed here; the rest each job reads from the environment.
export OUT NUM_SHARDS NUM_SLICES
positive NUM_SHARDS
positive NUM_SLICES
mkdir -p "$OUT/logs"

# -- SLURM ------------------------------------------------------------------------------

read -r -a sbatch_args <<<"${SBATCH_ARGS:-}"
submit() { # EXTRA_ARGS_VAR sbatch-args...: the id of the job submitted
  local -a more
  read -r -a more <<<"${!1:-}"
  shift
  local id
  id=$(sbatch --parsable --export=ALL --kill-on-invalid-dep=yes "${sbatch_args[@]}" "${more[@]}" "$@") ||
    die "sbatch $* failed"
  echo "${id%%;*}" # "id;cluster" on a federation
}
after() { [[ -z $1 ]] || echo "--dependency=afterok:$1"; }

# array_then_merge SBATCH_VAR TASKS ARRAY_FILE MERGE_FILE AFTER_ID: an array of TASKS (after job AFTER_ID,
# when given), then MERGE_FILE once every task has succeeded; prints "ARRAY_ID MERGE_ID".
array_then_merge() {
  local array merge
  # shellcheck disable=SC2046  # after prints one word or none
  array=$(submit "$1" --array="0-$(($2 - 1))" --output="$OUT/logs/%x-%A_%a.out" \
    $(after "$5") "$CLUSTER_DIR/$3") || return
  merge=$(submit MERGE_SBATCH --dependency="afterok:$array" --output="$OUT/logs/%x-%j.out" \
    "$CLUSTER_DIR/$4") || return
  echo "$array $merge"
}

# slurm_STAGE AFTER_ID: submit the stage (after job AFTER_ID, when given); print its last job's id.
slurm_gen_data() {
  local ids gen merge
  ids=$(array_then_merge GEN_SBATCH "$NUM_SHARDS" gen_data.sbatch merge_label.sbatch "$1")
  read -r gen merge <<<"$ids"
  say "gen-data: array job $gen ($NUM_SHARDS shards -> $OUT/part-*); merge and label: job $merge -> $OUT/labelled"
  echo "$merge"
}

slurm_eval() {
  local ids array merge
  ids=$(array_then_merge EVAL_SBATCH "$NUM_SLICES" eval.sbatch eval_merge.sbatch "$1")
  read -r array merge <<<"$ids"
  say "eval: array job $array ($NUM_SLICES slices of routes $lo:$hi of $SUITE); merge: job $merge -> $EVAL_DIR/all"
  echo "$merge"
}

slurm_train() {
  local id
  # shellcheck disable=SC2046
  id=$(submit TRAIN_SBATCH --output="$OUT/logs/%x-%j.out" $(after "$1") "$CLUSTER_DIR/train.sbatch")
  say "train: job $id -> $TRAIN_DIR"
  echo "$id"
}

# -- here (--local) ---------------------------------------------------------------------

local_array() { # SCRIPT COUNT: run array indices 0..COUNT-1 of SCRIPT here
  local script=$1 count=$2 i
  local -a pids=()
  for ((i = 0; i < count; i++)); do
    say "local: $(basename "$script") index $i of $count"
    if [[ ${LOCAL_PARALLEL:-0} == 1 ]]; then
      TASK_INDEX=$i bash "$script" &
      pids+=($!)
    else
      TASK_INDEX=$i bash "$script" || die "$(basename "$script") index $i failed"
    fi
  done
  for i in "${!pids[@]}"; do
    wait "${pids[$i]}" || die "$(basename "$script") index $i failed"
  done
}

local_gen_data() {
  local_array "$CLUSTER_DIR/gen_data.sbatch" "$NUM_SHARDS"
  bash "$CLUSTER_DIR/merge_label.sbatch" || die "merge_label.sbatch failed"
}

local_eval() {
  local_array "$CLUSTER_DIR/eval.sbatch" "$NUM_SLICES"
  bash "$CLUSTER_DIR/eval_merge.sbatch" || die "eval_merge.sbatch failed"
}

local_train() { bash "$CLUSTER_DIR/train.sbatch" || die "train.sbatch failed"; }

# -- the stage --------------------------------------------------------------------------

if [[ $stage == all && $AGENT == php && -z $CHECKPOINT ]]; then
  export CHECKPOINT=$TRAIN_DIR/best.pt # the model trained by the train stage drives the eval
fi
if [[ $stage == eval || $stage == all ]]; then # the suite is read once, and checked before any job starts
  SUITE_ROUTES=$(suite_size)
  export SUITE_ROUTES
  range=$(suite_range)
  read -r lo hi <<<"$range"
  slice_of 0 "$NUM_SLICES" "$lo" "$hi" >/dev/null
fi
stages=("$stage")
[[ $stage != all ]] || stages=(gen-data train eval)
last=${AFTER:-}
for s in "${stages[@]}"; do
  if [[ $CLUSTER_LOCAL == 1 ]]; then
    "local_${s//-/_}"
  else
    command -v sbatch >/dev/null || die "sbatch is not on PATH: run this on a SLURM login node, or use --local"
    last=$(slurm_"${s//-/_}" "$last")
  fi
done
[[ $CLUSTER_LOCAL == 1 ]] || echo "$last"
