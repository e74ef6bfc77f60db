#!/usr/bin/env bash
# The whole test suite: install dependencies, build (Release, warnings as errors), run ctest.
# Usage: scripts/test.sh [extra ctest arguments, e.g. -L unit]
set -euo pipefail
cd "$(dirname "$0")/.."
bash deploy/install-deps.sh
cmake --preset release >/dev/null
cmake --build --preset release -j"$(nproc)"
# PoCL: one CPU device, a writable kernel cache, no stray ICDs.
export OCL_ICD_FILENAMES="${OCL_ICD_FILENAMES:-libpocl.so.2}"
export POCL_MAX_PTHREAD_COUNT="${POCL_MAX_PTHREAD_COUNT:-$(nproc)}"
ctest --preset release -j"$(nproc)" "$@"
