#!/usr/bin/env bash
# The service and cluster tests, ROUNDS times in a row (default 10), with `stress -c <cores>`
# beside them: a test that passes only on a quiet machine fails here (issue 29). Stops at the
# first failing round and says which tests failed.
# Usage: scripts/soak-tests.sh [rounds] [extra ctest arguments]
set -euo pipefail
cd "$(dirname "$0")/.."
rounds="${1:-10}"
shift || true
# shellcheck source=scripts/build.sh
source scripts/build.sh
cores="$(nproc)"
export OCL_ICD_FILENAMES=libpocl.so.2 POCL_MAX_PTHREAD_COUNT="$cores"
stress -c "$cores" > /dev/null 2>&1 &
load=$!
trap 'kill "$load" 2>/dev/null || true' EXIT
for round in $(seq 1 "$rounds"); do
  start=$(date +%s)
  if ! ctest --preset release -L 'service|cluster' -j"$cores" "$@" > "build/release/soak-$round.log" 2>&1; then
    echo "round $round of $rounds failed:"
    grep -E "\(Failed\)|\(Timeout\)|\*\*\*" "build/release/soak-$round.log" || tail -n 30 "build/release/soak-$round.log"
    exit 1
  fi
  echo "round $round of $rounds: $(grep -E 'tests passed' "build/release/soak-$round.log") ($(( $(date +%s) - start )) s)"
done
