#!/usr/bin/env bash
# Batch throughput (docs/batch.md): 100 small maps through the daemon with the C++ client's batch
# and the Python client's submit_many, beside a process per map (`hbaked bake`), medians of 3
# rounds. A few minutes on 2 cores. BUILD_DIR selects the build (default build/release); extra
# arguments go to bench/batch.py (e.g. --maps 10 --repeat 1 with BATCH_MD=/tmp/batch.md for a
# smoke test).
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD_DIR="${BUILD_DIR:-build/release}"
if [[ "$BUILD_DIR" == build/release ]]; then source scripts/build.sh --target hbaked hbake; fi
export OCL_ICD_FILENAMES="${OCL_ICD_FILENAMES:-libpocl.so.2}"
export POCL_MAX_PTHREAD_COUNT="${POCL_MAX_PTHREAD_COUNT:-$(nproc)}"
export HBAKE_CACHE_DIR="${HBAKE_CACHE_DIR:-$BUILD_DIR/kernel-cache}"
export POCL_CACHE_DIR="${POCL_CACHE_DIR:-$BUILD_DIR/pocl-cache}"
/usr/bin/python3 bench/batch.py "$BUILD_DIR" "${BATCH_MD:-docs/batch.md}" "$@"
