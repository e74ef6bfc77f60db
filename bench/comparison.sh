#!/usr/bin/env bash
# The seed's comparison table, measured: bakes three classes of height maps, renders every
# method under 7 elevations x 16 azimuths against exact-horizon ground truth, and rewrites
# docs/comparison.md and docs/comparison_*.png. About a minute on 2 cores at the default 128².
# BUILD_DIR selects the build (default build/release); extra arguments go to hbake_comparison.
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD_DIR="${BUILD_DIR:-build/release}"
if [[ "$BUILD_DIR" == build/release ]]; then source scripts/build.sh --target hbake_comparison; fi
export OCL_ICD_FILENAMES="${OCL_ICD_FILENAMES:-libpocl.so.2}"
out="$BUILD_DIR/bench/comparison"
"$BUILD_DIR/bench/hbake_comparison" --size 128 --out "$out" "$@"
/usr/bin/python3 bench/comparison_report.py "$out" docs/comparison.md docs
echo "wrote docs/comparison.md and docs/comparison_*.png" >&2
