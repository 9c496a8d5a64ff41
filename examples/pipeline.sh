#!/usr/bin/env bash
# A small end-to-end pipeline: simulate, label, check, look at a frame.
#   bash examples/pipeline.sh [OUT_DIR]
set -euo pipefail
out="${1:-runs/example}"
mkdir -p "$out"
# Raw dataset from a config file (flags given explicitly would win over it), piped into the labeller.
php gen-data --config examples/gen_config.json -o "$out/raw" --overwrite \
  | php label - -o "$out/labelled" --overwrite
php info "$out/labelled" --json
# Episode 1, frame 10: four cameras, the BEV label panels and the planned lane in the front view.
php view "$out/labelled" --episode 1 --frame 10 -o "$out/frame.png"
