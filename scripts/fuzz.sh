#!/usr/bin/env bash
# Builds the libFuzzer targets (clang) and runs each for a bounded time.
# Usage: scripts/fuzz.sh [seconds per target, default 45]. HBAKE_FUZZ_PRESET picks the build: "fuzz"
# (the default, the targets alone) or "asan" (the sanitizer build, which holds them too: CI runs
# its tests and then fuzzes the same build, one clang build instead of two). New inputs go to
# build/<preset>/corpus; the committed seeds in tests/fuzz/corpus are read only. A crash leaves
# build/<preset>/crash-*.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-45}"
preset="${HBAKE_FUZZ_PRESET:-fuzz}"
build="build/$preset"
cmake --preset "$preset" >/dev/null
cmake --build --preset "$preset" -j"$(nproc)" --target fuzz_spec fuzz_engine fuzz_http
export OCL_ICD_FILENAMES="${OCL_ICD_FILENAMES:-libpocl.so.2}" POCL_MAX_PTHREAD_COUNT=1
# PoCL's ICD alone: ocl-icd also loads every other ICD it finds (Mesa's clover and rusticl, which
# install-deps brings for the portability suite), and those leak at exit, which LeakSanitizer
# would report. The asan test preset sets the same.
if [ -f /etc/OpenCL/vendors/pocl.icd ]; then export OCL_ICD_VENDORS=/etc/OpenCL/vendors/pocl.icd; fi
export HBAKE_CACHE_DIR="$PWD/$build/kernel-cache" POCL_CACHE_DIR="$PWD/$build/pocl-cache"
export LSAN_OPTIONS="suppressions=$PWD/tests/fuzz/lsan.supp"
for target in spec engine http; do
  mkdir -p "$build/corpus/$target"
  echo "fuzz_$target: ${seconds}s"
  log="$build/fuzz_$target.log"
  status=0
  "$build/tests/fuzz/fuzz_$target" -max_total_time="$seconds" -rss_limit_mb=4096 \
    -artifact_prefix="$build/" -print_final_stats=1 \
    "$build/corpus/$target" "tests/fuzz/corpus/$target" > "$log" 2>&1 || status=$?
  grep -E "^(Done|stat::number_of_executed_units|==|unsound|input)" "$log" || true
  if [ "$status" -ne 0 ]; then
    echo "fuzz_$target failed (exit $status); the input is in $build/crash-* or leak-*:"
    tail -n 40 "$log"
    exit 1
  fi
done
