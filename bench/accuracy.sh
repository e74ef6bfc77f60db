#!/usr/bin/env bash
# Accuracy and time of every horizon setting against the reference; rewrites docs/accuracy.md
# and docs/accuracy_pareto.png. A few minutes on 2 cores (the reference at D = 1024 and the
# march grid dominate). BUILD_DIR selects the build (default build/release).
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD_DIR="${BUILD_DIR:-build/release}"
if [[ "$BUILD_DIR" == build/release ]]; then source scripts/build.sh --target hbake_accuracy; fi
export OCL_ICD_FILENAMES="${OCL_ICD_FILENAMES:-libpocl.so.2}"
results="$BUILD_DIR/bench/accuracy.jsonl"
"$BUILD_DIR/bench/hbake_accuracy" "$@" > "$results"
/usr/bin/python3 bench/accuracy_report.py "$results" docs/accuracy.md docs/accuracy_pareto.png
echo "wrote docs/accuracy.md and docs/accuracy_pareto.png" >&2
