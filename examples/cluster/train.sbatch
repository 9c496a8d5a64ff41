#!/usr/bin/env bash
# php train across nodes with torchrun: one srun task per node (train_node.sh), each starting
# NPROC_PER_NODE processes (default: the node's GPUs, else 1); node 0 is the rendezvous
# (static: --master-addr, --master-port, --node-rank from SLURM_NODEID). Rank 0 writes
# $TRAIN_DIR, which every node must see (a shared file system). A job requeued or run again
# continues the run from its last.pt (--resume). submit.sh train submits it.
#SBATCH --job-name=php-train
#SBATCH --nodes=2
#SBATCH --ntasks-per-node=1
#SBATCH --gpus-per-node=1
#SBATCH --cpus-per-task=8
#SBATCH --mem=64G
#SBATCH --time=12:00:00
#SBATCH --requeue
set -euo pipefail
export CLUSTER_DIR=${CLUSTER_DIR:-${SLURM_SUBMIT_DIR:-$PWD}/examples/cluster} # sbatch runs a copy of this file
# shellcheck source=common.sh
. "$CLUSTER_DIR/common.sh"

# Decided once, here, so that every node starts the same way.
if [[ -f $TRAIN_DIR/last.pt ]]; then
  export TRAIN_MODE=--resume
elif [[ -f $TRAIN_DIR/config.json ]]; then
  export TRAIN_MODE=--overwrite # a run that stopped before its first checkpoint: start it again
else
  export TRAIN_MODE=
fi

if [[ $CLUSTER_LOCAL == 1 ]]; then
  port=$("$PHP_PYTHON" -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
  export NNODES=1 NODE_RANK=0 NPROC_PER_NODE MASTER_ADDR=127.0.0.1 MASTER_PORT=${MASTER_PORT:-$port}
  say "train (local): 1 node x $NPROC_PER_NODE processes on $TRAIN_DEVICE -> $TRAIN_DIR"
  bash "$CLUSTER_DIR/train_node.sh"
else
  [[ -n ${SLURM_JOB_ID:-} ]] || die "not in a SLURM job: submit with submit.sh train, or run submit.sh train --local"
  hosts=$(scontrol show hostnames "$SLURM_JOB_NODELIST") # not "| head -n 1": under pipefail a SIGPIPE fails it
  export MASTER_ADDR=${hosts%%$'\n'*} MASTER_PORT=${MASTER_PORT:-$((20000 + SLURM_JOB_ID % 20000))} NNODES=$SLURM_NNODES
  export NPROC_PER_NODE=${NPROC_PER_NODE:-${SLURM_GPUS_ON_NODE:-1}}
  say "train: $NNODES nodes x $NPROC_PER_NODE processes, rendezvous $MASTER_ADDR:$MASTER_PORT -> $TRAIN_DIR"
  # srun does not pass sbatch's --cpus-per-task on to its tasks (Slurm >= 22.05): given again.
  srun --ntasks-per-node=1 --cpus-per-task="${SLURM_CPUS_PER_TASK:-1}" --kill-on-bad-exit=1 \
    bash "$CLUSTER_DIR/train_node.sh"
fi
