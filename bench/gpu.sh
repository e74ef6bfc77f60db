#!/usr/bin/env bash
# The engine on a GPU (issue 12 item 5), in one short prepared run on a machine that has none of
# this project's Debian packages (docs/BENCHMARKS.md "GPU"; ../shared/STACK.md):
#
#   bash bench/gpu.sh bundle              # here: build and pack build/gpu-bundle (binaries, the
#                                         # ICD loader and every library they need, glibc too)
#   bash bench/gpu.sh run --out DIR       # there: the device tests and the engine benchmark on
#                                         # the first GPU (NVIDIA's OpenCL found by itself),
#                                         # results and logs in DIR
#   bash bench/gpu.sh report DIR          # here: the GPU section of docs/BENCHMARKS.md from DIR
#   bash bench/gpu.sh --dry-run           # all three here on PoCL at small sizes, the benchmark
#                                         # rows on rusticl too (where mesa-opencl-icd is); the
#                                         # report goes to build/gpu-dry-run/, docs/ untouched
#
# On the lent machine (device tool): carry build/gpu-bundle, run `bash bench/gpu.sh run --out
# $OUT`; the benchmark rows are 4096² and 8192², D = 64, all maps (target: 8192² in <= 0.5 s of
# horizon_integrate, >= 8.6 G texel·directions/s). Each step has its own time limit so the whole
# run stays under 5 minutes.
set -euo pipefail
cd "$(dirname "$0")/.."
BUNDLE="${BUNDLE:-build/gpu-bundle}"

bundle() {
  source scripts/build.sh --target hbake_bench device_sweep_tests golden_tests
  rm -rf "$BUNDLE"
  mkdir -p "$BUNDLE/bin" "$BUNDLE/lib"
  local bins=(build/release/bench/hbake_bench build/release/tests/device_sweep_tests
              build/release/tests/golden_tests)
  cp "${bins[@]}" "$BUNDLE/bin/"
  # Every shared library the binaries load, the dynamic loader and the OpenCL ICD loader
  # included: run through the carried loader they need nothing of the host but its GPU driver.
  ldd "${bins[@]}" | awk '$3 ~ /^\// {print $3} $1 ~ /^\/lib64\/ld-linux/ {print $1}' | sort -u |
    while read -r lib; do cp -L "$lib" "$BUNDLE/lib/"; done
  # glibc's other parts, which the host's GPU driver links (libpthread, libdl, librt): from the
  # same glibc as the carried loader, never the host's.
  for lib in libpthread.so.0 libdl.so.2 librt.so.1; do
    cp -L "/lib/x86_64-linux-gnu/$lib" "$BUNDLE/lib/"
  done
  du -sh "$BUNDLE" >&2
}

# NVIDIA's OpenCL driver (or any vendor's listed in /etc/OpenCL/vendors), for the ICD loader.
find_icd() {
  if [[ -n "${OCL_ICD_FILENAMES:-}" ]]; then return; fi
  local candidates=()
  mapfile -t candidates < <(ldconfig -p 2>/dev/null | awk '/libnvidia-opencl\.so/ {print $NF}')
  candidates+=(/usr/lib/x86_64-linux-gnu/libnvidia-opencl.so.1 /usr/lib64/libnvidia-opencl.so.1
               /usr/local/nvidia/lib64/libnvidia-opencl.so.1 /usr/local/nvidia/lib/libnvidia-opencl.so.1)
  for f in "${candidates[@]}"; do
    if [[ -e "$f" ]]; then export OCL_ICD_FILENAMES="$f"; return; fi
  done
  for icd in /etc/OpenCL/vendors/*.icd; do
    [[ -e "$icd" ]] || continue
    export OCL_ICD_FILENAMES="$(head -n1 "$icd")"
    return
  done
  echo "gpu.sh: no OpenCL driver found (ldconfig, /usr/lib*, /usr/local/nvidia, /etc/OpenCL/vendors)" >&2
  return 1
}

run() {
  local out="" dry=0
  while [[ $# -gt 0 ]]; do
    case "$1" in
      --out) out="$2"; shift 2 ;;
      --dry-run) dry=1; shift ;;
      *) echo "gpu.sh run: unknown argument $1" >&2; return 2 ;;
    esac
  done
  [[ -n "$out" ]] || { echo "gpu.sh run: --out DIR" >&2; return 2; }
  mkdir -p "$out"
  local b; b="$(cd "$BUNDLE" && pwd)"
  local loader; loader="$(ls "$b"/lib/ld-linux-x86-64.so.* | head -n1)"
  if [[ $dry == 1 ]]; then export OCL_ICD_FILENAMES="${OCL_ICD_FILENAMES:-libpocl.so.2}"; else find_icd; fi
  export HBAKE_CACHE_DIR="$out/kernel-cache" HBAKE_TEST_DATA="$PWD/tests/data"
  # Limits that add up to 4.5 minutes at most: the device tool gives 10 per command and 15 in
  # all, so a hang leaves time to run again.
  local sizes=(4096 8192) t_tests=60 t_bench=75
  if [[ $dry == 1 ]]; then sizes=(512 1024); t_tests=400; t_bench=300; fi
  {
    echo "icd: $OCL_ICD_FILENAMES"
    echo "host: $(nproc) cores, $(uname -r)"
    command -v nvidia-smi >/dev/null && nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader
  } > "$out/machine.txt" 2>&1 || true
  # The device tests: the sweep's own (exactness, chunking, layouts) and the golden hard cases
  # (every map against the CPU reference, stated tolerances), on the first GPU ("any").
  for t in device_sweep_tests golden_tests; do
    local start=$SECONDS rc=0
    timeout "$t_tests" "$loader" --library-path "$b/lib" "$b/bin/$t" --gtest_brief=1 \
      > "$out/$t.log" 2>&1 || rc=$?
    echo "$t rc=$rc seconds=$((SECONDS - start)) $(grep -E '^\[  (PASSED|FAILED)  \]' "$out/$t.log" | tr '\n' ' ')" \
      >> "$out/tests.txt"
  done
  : > "$out/gpu.jsonl"
  for size in "${sizes[@]}"; do
    timeout "$t_bench" "$loader" --library-path "$b/lib" "$b/bin/hbake_bench" --size "$size" \
      --quality production --directions 64 --repeat 3 >> "$out/gpu.jsonl" 2>> "$out/bench.log" ||
      echo "hbake_bench --size $size: rc=$?" >> "$out/bench.log"
  done
  # Dry run: the same rows on Mesa's rusticl beside PoCL where it is installed (issue 27 item 6),
  # so the report shows the two implementations' stage times side by side.
  if [[ $dry == 1 && -f /etc/OpenCL/vendors/rusticl.icd ]]; then
    for size in "${sizes[@]}"; do
      RUSTICL_ENABLE=llvmpipe MESA_SHADER_CACHE_DIR="$out/mesa-cache" timeout "$t_bench" \
        "$loader" --library-path "$b/lib" "$b/bin/hbake_bench" --device rusticl:0 --size "$size" \
        --quality production --directions 64 --repeat 3 >> "$out/gpu.jsonl" 2>> "$out/bench.log" ||
        echo "hbake_bench --device rusticl:0 --size $size: rc=$?" >> "$out/bench.log"
    done
  fi
  cat "$out/tests.txt" "$out/gpu.jsonl" >&2
}

report() {
  local dir="$1" dst="${2:-docs/BENCHMARKS.md}"
  /usr/bin/python3 bench/gpu_report.py "$dir" "$dst"
  echo "wrote the GPU section of $dst" >&2
}

case "${1:-}" in
  bundle) bundle ;;
  run) shift; run "$@" ;;
  report) shift; report "$@" ;;
  --dry-run)
    bundle
    dir=build/gpu-dry-run
    rm -rf "$dir"
    run --dry-run --out "$dir"
    cp docs/BENCHMARKS.md "$dir/BENCHMARKS.md"
    report "$dir" "$dir/BENCHMARKS.md"
    ;;
  *) sed -n '2,18p' "$0" >&2; exit 2 ;;
esac
