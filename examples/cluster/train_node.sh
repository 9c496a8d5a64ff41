#!/usr/bin/env bash
# One node of a torchrun training (train.sbatch runs it on every node, through srun): node
# NODE_RANK (SLURM_NODEID) of NNODES starts NPROC_PER_NODE php train processes that meet at
# MASTER_ADDR:MASTER_PORT. Each process gets an equal share of the node's CPUs as torch threads.
set -euo pipefail
# shellcheck source=common.sh
. "$CLUSTER_DIR/common.sh"

if [[ $CLUSTER_LOCAL == 1 ]]; then
  node_rank=${NODE_RANK:-0}
else
  node_rank=${SLURM_NODEID:?no node rank: run through train.sbatch}
fi
for name in NNODES NPROC_PER_NODE MASTER_ADDR MASTER_PORT; do
  [[ -n ${!name:-} ]] || die "$name is not set: run through train.sbatch"
done
positive NPROC_PER_NODE
cpus=${SLURM_CPUS_PER_TASK:-$(nproc)}
threads=$((cpus / NPROC_PER_NODE > 0 ? cpus / NPROC_PER_NODE : 1))
read -r -a data <<<"$TRAIN_DATA"
read -r -a extra <<<"$TRAIN_ARGS"
args=(--preset "$PRESET" --device "$TRAIN_DEVICE" --workers "$threads")
[[ -z $STEPS ]] || args+=(--steps "$STEPS")
[[ -z $TRAIN_VAL ]] || args+=(--val "$TRAIN_VAL")
[[ -z ${TRAIN_MODE:-} ]] || args+=("$TRAIN_MODE")
say "train node $node_rank of $NNODES: $NPROC_PER_NODE processes, $threads threads each"
OMP_NUM_THREADS=$threads exec torchrun --nnodes "$NNODES" --nproc-per-node "$NPROC_PER_NODE" \
  --node-rank "$node_rank" --master-addr "$MASTER_ADDR" --master-port "$MASTER_PORT" \
  -m php_cli train "${data[@]}" "${args[@]}" "${extra[@]}" -o "$TRAIN_DIR"
