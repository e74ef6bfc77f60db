#!/usr/bin/env bash
# Builds the libFuzzer targets (preset "fuzz", clang) and runs each for a bounded time.
# Usage: scripts/fuzz.sh [seconds per target, default 45]. New inputs go to build/fuzz/corpus;
# the committed seeds in tests/fuzz/corpus are read only. A crash leaves build/fuzz/crash-*.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-45}"
cmake --preset fuzz >/dev/null
cmake --build --preset fuzz -j"$(nproc)"
export OCL_ICD_FILENAMES="${OCL_ICD_FILENAMES:-libpocl.so.2}" POCL_MAX_PTHREAD_COUNT=1
export HBAKE_CACHE_DIR="$PWD/build/fuzz/kernel-cache" POCL_CACHE_DIR="$PWD/build/fuzz/pocl-cache"
export LSAN_OPTIONS="suppressions=$PWD/tests/fuzz/lsan.supp"
for target in spec engine http; do
  mkdir -p "build/fuzz/corpus/$target"
  echo "fuzz_$target: ${seconds}s"
  log="build/fuzz/fuzz_$target.log"
  status=0
  build/fuzz/tests/fuzz/fuzz_$target -max_total_time="$seconds" -rss_limit_mb=4096 \
    -artifact_prefix=build/fuzz/ -print_final_stats=1 \
    "build/fuzz/corpus/$target" "tests/fuzz/corpus/$target" > "$log" 2>&1 || status=$?
  grep -E "^(Done|stat::number_of_executed_units|==|unsound|input)" "$log" || true
  if [ "$status" -ne 0 ]; then
    echo "fuzz_$target failed (exit $status); the input is in build/fuzz/crash-* or leak-*:"
    tail -n 40 "$log"
    exit 1
  fi
done
