#!/usr/bin/env bash
# Installs dependencies and builds the Release preset (warnings as errors); extra arguments are
# passed to `cmake --build` (e.g. --target hbaked). Also sets the PoCL environment for callers
# that source it: one CPU device pinned, all cores, no stray ICDs.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
bash deploy/install-deps.sh
cmake --preset release >/dev/null
cmake --build --preset release -j"$(nproc)" "$@"
export OCL_ICD_FILENAMES="${OCL_ICD_FILENAMES:-libpocl.so.2}"
export POCL_MAX_PTHREAD_COUNT="${POCL_MAX_PTHREAD_COUNT:-$(nproc)}"
