# shellcheck shell=bash
# Sourced by every script in examples/cluster/, never run on its own: the settings and their
# defaults (environment variables; README.md lists them), php on PATH, loud failures, this
# task's array index and the routes of an eval slice.

shopt -s inherit_errexit

die() {
  printf 'cluster: error: %s\n' "$*" >&2
  exit 1
}
say() { printf 'cluster: %s\n' "$*" >&2; }

# CLUSTER_LOCAL=1 (submit.sh --local): no SLURM; the array indices run here, two by default.
: "${CLUSTER_LOCAL:=0}"
if [[ $CLUSTER_LOCAL == 1 ]]; then
  : "${NUM_SHARDS:=2}" "${NUM_SLICES:=2}" "${NPROC_PER_NODE:=2}" "${TRAIN_DEVICE:=cpu}"
fi

# -- where everything goes: part-I, raw, labelled, train, eval-AGENT-SUITE, logs
: "${OUT:=runs/cluster}"
OUT=$(realpath -m "$OUT") # absolute: a job may start in another folder

# -- gen-data (gen_data.sbatch, merge_label.sbatch)
: "${NUM_SHARDS:=8}" # = gen_data.sbatch's #SBATCH --array=0-7
: "${EPISODES:=400}" # episodes of the whole work plan, over all shards
: "${FRAMES:=40}"    # recorded frames per episode
: "${TOWNS:=}"       # NAME,NAME,...; empty: every training town
: "${SEED:=0}"       # base seed; episode i simulates SEED * 100003 + i
: "${GEN_ARGS:=}"    # more php gen-data flags, e.g. "--set focus_camera=true"
: "${LABEL_ARGS:=}"  # more php label flags, e.g. "--nd 20"

# -- eval (eval.sbatch, eval_merge.sbatch)
: "${NUM_SLICES:=8}" # = eval.sbatch's #SBATCH --array=0-7
: "${SUITE:=short}"  # short, long, routes42 or a suite JSON file
: "${AGENT:=php}"    # php, privileged or autopilot
: "${CHECKPOINT:=}"  # the php agent's checkpoint; empty: php eval's default, the shipped model
: "${ROUTES:=}"      # i:j: slice only these routes of the suite; empty: all of them
: "${EVAL_ARGS:=}"   # more php eval flags, e.g. "--record"
: "${EVAL_DIR:=$OUT/eval-$AGENT-$(basename "${SUITE%.json}")}"

# -- train (train.sbatch, train_node.sh)
: "${TRAIN_DATA:=$OUT/labelled}" # labelled datasets, separated by spaces
: "${TRAIN_VAL:=}"               # a labelled dataset validated on after each epoch
: "${TRAIN_DIR:=$OUT/train}"     # the run folder
: "${PRESET:=small}"             # paper, small or tiny
: "${STEPS:=}"                   # optimiser steps; empty: php train's default (epochs)
: "${TRAIN_DEVICE:=auto}"        # auto (cuda when there is one), cuda or cpu
: "${TRAIN_ARGS:=}"              # more php train flags, e.g. "--batch-size 32 --epochs 20"

# Worker processes of gen-data, label and eval: the task's CPUs.
: "${WORKERS:=${SLURM_CPUS_PER_TASK:-1}}"

if [[ -n ${PHP_VENV:-} ]]; then
  # shellcheck source=/dev/null
  . "$PHP_VENV/bin/activate"
fi
command -v php >/dev/null || die "php is not on PATH: activate the project's venv first, or set PHP_VENV"
: "${PHP_PYTHON:=$(dirname "$(command -v php)")/python}" # the python that imports php_cli
[[ -x $PHP_PYTHON ]] || PHP_PYTHON=python3

positive() { # NAME: die unless $NAME is a whole number >= 1
  [[ ${!1} =~ ^[1-9][0-9]*$ ]] || die "$1=${!1}: must be a whole number >= 1"
}

array_index() { # COUNT: this task's index, 0..COUNT-1, checked against the array SLURM started
  local count=$1 index=${SLURM_ARRAY_TASK_ID:-${TASK_INDEX:-}}
  [[ -n $index ]] || die "no array index: submit this with submit.sh, or run submit.sh STAGE --local"
  if [[ -n ${SLURM_ARRAY_TASK_COUNT:-} ]] &&
    ((SLURM_ARRAY_TASK_COUNT != count || SLURM_ARRAY_TASK_MIN != 0 || SLURM_ARRAY_TASK_MAX != count - 1)); then
    die "array ${SLURM_ARRAY_TASK_MIN}-${SLURM_ARRAY_TASK_MAX} ($SLURM_ARRAY_TASK_COUNT tasks) does not match" \
      "$count parts: submit with --array=0-$((count - 1))"
  fi
  ((index >= 0 && index < count)) || die "array index $index outside 0-$((count - 1))"
  echo "$index"
}

suite_size() { # the number of routes of SUITE (SUITE_ROUTES, which submit.sh sets, else read)
  [[ -z ${SUITE_ROUTES:-} ]] || { echo "$SUITE_ROUTES" && return; }
  "$PHP_PYTHON" -c 'import sys; from php_cli.evaluate.suites import load_suite
print(len(load_suite(sys.argv[1]).routes))' "$SUITE" || die "SUITE=$SUITE: cannot read the suite"
}

suite_range() { # "LO HI": the routes LO..HI-1 of SUITE that the slices split (ROUTES, else all)
  local n lo hi
  n=$(suite_size)
  if [[ -z $ROUTES ]]; then
    echo "0 $n"
    return
  fi
  [[ $ROUTES =~ ^([0-9]+):([0-9]+)$ ]] || die "ROUTES=$ROUTES: expected i:j, e.g. 0:16"
  lo=${BASH_REMATCH[1]} hi=${BASH_REMATCH[2]}
  ((lo < hi && hi <= n)) || die "ROUTES=$ROUTES: not a slice of the $n routes of $SUITE"
  echo "$lo $hi"
}

slice_of() { # INDEX COUNT LO HI: "i:j", slice INDEX of COUNT near-equal slices of routes LO..HI-1
  local k=$1 count=$2 lo=$3 hi=$4
  ((count <= hi - lo)) || die "NUM_SLICES=$count: more slices than the $((hi - lo)) routes"
  echo "$((lo + k * (hi - lo) / count)):$((lo + (k + 1) * (hi - lo) / count))"
}
