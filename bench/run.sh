#!/usr/bin/env bash
# Engine benchmarks on this machine's default OpenCL device; rewrites docs/BENCHMARKS.md.
# Each configuration runs in its own process (peak RSS per configuration), one warm-up bake
# then REPEAT timed bakes; the table quotes medians.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/build.sh --target hbake_bench
REPEAT="${REPEAT:-3}"
bin=build/release/bench/hbake_bench
results=build/release/bench/results.jsonl
: > "$results"
run() { echo "bench: $*" >&2; "$bin" --repeat "$REPEAT" "$@" >> "$results"; }

for size in 1024 2048; do
  run --size "$size" --quality draft
  run --size "$size" --quality production
  run --size "$size" --quality production --outputs normal
done
# Lane packing: scalar vs packed march, same map and spec.
run --size 1024 --quality production --lanes 1
run --size 1024 --quality production --lanes 4
run --size 1024 --quality production --lanes 8
# Reference quality is the CPU double-precision path: ground truth, priced here at 128^2.
run --size 128 --quality reference --repeat 1

/usr/bin/python3 bench/report.py "$results" docs/BENCHMARKS.md
echo "wrote docs/BENCHMARKS.md" >&2
