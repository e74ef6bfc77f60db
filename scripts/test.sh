#!/usr/bin/env bash
# The whole test suite: install dependencies, build, run ctest.
# Usage: scripts/test.sh [extra ctest arguments, e.g. -L unit]
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/build.sh
ctest --preset release -j"$(nproc)" "$@"
