#!/usr/bin/env bash
# The paper's comparison, end to end: data, Table IV's variants and the end-to-end baseline, every agent
# on town01 / short / long / routes42, then OUT/RESULTS.md and OUT/figures (php_cli/reproduce/).
#   bash examples/reproduce.sh [--quick] [-o DIR] [--dry-run]     (default DIR: runs/reproduce)
# Rerun the same command after a stop: finished steps are skipped, training and suites resume.
set -euo pipefail
cd "$(dirname "$0")/.."
exec python -m php_cli.reproduce "$@"
