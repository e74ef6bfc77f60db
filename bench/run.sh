#!/usr/bin/env bash
# Engine benchmarks on this machine's default OpenCL device; rewrites docs/BENCHMARKS.md.
# Each configuration runs in its own process (peak RSS per configuration), one warm-up bake
# then REPEAT timed bakes; the table quotes medians.
set -euo pipefail
cd "$(dirname "$0")/.."
# BUILD_DIR: an existing build to use instead of building build/release.
BUILD_DIR="${BUILD_DIR:-build/release}"
if [[ "$BUILD_DIR" == build/release ]]; then
  source scripts/build.sh --target hbake_bench hbake_bench_encode hbaked hbake_service_bench
fi
export OCL_ICD_FILENAMES="${OCL_ICD_FILENAMES:-libpocl.so.2}"
REPEAT="${REPEAT:-3}"
bin=$BUILD_DIR/bench/hbake_bench
results=$BUILD_DIR/bench/results.jsonl
: > "$results"
LOAD_BEFORE="$(cut -d' ' -f1-3 /proc/loadavg)"
run() { echo "bench: $*" >&2; "$bin" --repeat "$REPEAT" "$@" >> "$results"; }

for size in 1024 2048; do
  run --size "$size" --quality draft
  # --baseline: the native scalar C++/OpenMP sweep timed after it, same process (issue 12).
  run --size "$size" --quality production --baseline
  run --size "$size" --quality production --outputs normal
  # The march at the settings the presets used before the sweep (same map and outputs).
  run --size "$size" --quality draft --algorithm march
  run --size "$size" --quality production --algorithm march
done
run --size 2048 --quality production --borders clamp
# Lane packing: scalar vs packed, same map and spec, both horizon algorithms.
for lanes in 1 4 8; do
  run --size 1024 --quality production --algorithm march --lanes "$lanes"
  run --size 1024 --quality production --lanes "$lanes"
done
# Reference quality is the CPU double-precision path: ground truth, priced here at 128^2.
run --size 128 --quality reference --repeat 1
# The march as accurate as the production sweep (docs/accuracy.md: D = 16, 1024 steps).
run --size 2048 --quality production --algorithm march --directions 16 --steps 1024 --repeat 1

# Memory at 4096² and 8192², all maps (issue 12 item 4): one bake each, no warm-up (the program
# cache is warm by now; a warm-up would double the longest rows).
run --size 4096 --quality production --repeat 1 --warmup 0
run --size 8192 --quality production --repeat 1 --warmup 0
# The whole one-shot process (issue 12 item 3): hbaked bake of the same map as a 16-bit PNG.
export ONESHOT_RESULTS=$BUILD_DIR/bench/oneshot.jsonl
: > "$ONESHOT_RESULTS"
scratch=$(mktemp -d)
trap 'rm -rf "$scratch"' EXIT
for size in 2048 8192; do
  echo "bench: one-shot hbaked bake at $size²" >&2
  "$BUILD_DIR/bench/hbake_bench_encode" --size "$size" --write-height "$scratch/h$size.png"
  /usr/bin/python3 bench/oneshot.py "$BUILD_DIR/server/hbaked" "$scratch/h$size.png" "$size" \
    "$([[ $size == 2048 ]] && echo "$REPEAT" || echo 1)" >> "$ONESHOT_RESULTS"
  rm -f "$scratch/h$size.png"
done
# Through the service: a 2048² bake end to end against the one-shot (also rewrites
# docs/service-benchmarks.md).
export SERVICE_RESULT=$BUILD_DIR/bench/service.json
rm -f "$SERVICE_RESULT"
BUILD_DIR="$BUILD_DIR" bash bench/service.sh > /dev/null

# Other work on the machine skews timings: the load averages around the run go in the report.
export BENCH_LOAD="before: $LOAD_BEFORE; after: $(cut -d' ' -f1-3 /proc/loadavg)"
/usr/bin/python3 bench/report.py "$results" docs/BENCHMARKS.md
echo "wrote docs/BENCHMARKS.md" >&2
