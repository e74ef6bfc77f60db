#!/usr/bin/env bash
# Every kernel under Oclgrind (issue 27, item 2): tiny bakes (16² from examples/rocks.png) of
# every map with march and sweep, wrap and clamp, and of a scene (a fixed light: the shadow
# map's horizon toward it; a sky band; one bounce), on Oclgrind's simulated GPU device (the
# launch policy's GPU branch: lanes 1, the runtime's work-groups, warp-sized sweep groups)
# with --data-races --check-api --uninitialized. Fails on:
#   - any Oclgrind report (its log must stay empty: docs/numerics.md says why it is clean),
#   - a bake that fails or crashes,
#   - a kernel the engine can build (kernel_variants) that no run executed (integrate_slopes is
#     the test-only engine_testing path: tests/device_*),
#   - any map that differs from PoCL's bake of the same spec by a single bit (idiff, zero
#     tolerance).
# Two workarounds for Oclgrind 21.10 itself, both reduced in docs/numerics.md: kernels built
# with -cl-opt-disable (optimised kernels crash its --uninitialized plugin, a segfault in
# Uninitialized::instructionExecuted), and released buffers kept (KEEP_SO: a reused buffer id
# keeps the old buffer's shadow size, which reports every value past it as uninitialized).
# Usage: scripts/oclgrind-kernels.sh HBAKED KERNEL_VARIANTS KEEP_SO HEIGHT_PNG
# Exit: 0 clean; 1 a failure above; 77 oclgrind absent (skip).
set -euo pipefail
hbaked=${1:?usage: oclgrind-kernels.sh HBAKED KERNEL_VARIANTS KEEP_SO HEIGHT_PNG}
variants=${2:?} keep=${3:?} height=${4:?}
if ! command -v oclgrind >/dev/null; then
  echo "oclgrind-kernels: SKIP: oclgrind not found (deploy/install-deps.sh installs it)"
  exit 77
fi
rt=""
for d in /usr/lib/oclgrind /usr/lib/x86_64-linux-gnu/oclgrind /usr/local/lib; do
  if [ -f "$d/liboclgrind-rt.so" ]; then rt="$d/liboclgrind-rt.so"; break; fi
done
if [ -z "$rt" ]; then
  echo "oclgrind-kernels: FAIL: oclgrind is installed but liboclgrind-rt.so was not found"
  exit 1
fi
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
oiiotool "$height" --resize 16x16 -o "$work/h16.png"
cat >"$work/scene.json" <<'JSON'
{"lights": [{"type": "directional", "elevation": 30, "azimuth": 45},
            {"type": "directional", "elevation": [0, 90]}],
 "interreflection": {"bounces": 1, "albedo": 0.5, "ao": true}}
JSON
all_maps=normal,shadowed_normal,ao,bent_normal,rnm,horizon,curvature,cavity
runs=(
  "march-wrap|--algorithm march --borders wrap --outputs $all_maps"
  "march-clamp|--algorithm march --borders clamp --outputs $all_maps"
  "sweep-wrap|--algorithm sweep --borders wrap --outputs $all_maps"
  "sweep-clamp|--algorithm sweep --borders clamp --outputs $all_maps"
  "scene-sweep-wrap|--algorithm sweep --borders wrap --scene $work/scene.json"
  "scene-march-clamp|--algorithm march --borders clamp --scene $work/scene.json"
)
failures=0 reports=0
start=$(date +%s)
for run in "${runs[@]}"; do
  name=${run%%|*} args=${run#*|}
  # shellcheck disable=SC2086  # args are separate flags
  common=(bake "$work/h16.png" -q --directions 4 $args)
  # A fresh binary cache per run: Oclgrind's build options are not part of hbake's cache key.
  if ! env -u OCL_ICD_FILENAMES HBAKE_CACHE_DIR="$work/cache-$name" \
      LD_LIBRARY_PATH="$(dirname "$rt")${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}" \
      LD_PRELOAD="$keep:$rt" OCLGRIND_DATA_RACES=1 OCLGRIND_CHECK_API=1 \
      OCLGRIND_UNINITIALIZED=1 OCLGRIND_BUILD_OPTIONS=-cl-opt-disable OCLGRIND_INST_COUNTS=1 \
      OCLGRIND_LOG="$work/$name.log" \
      "$hbaked" "${common[@]}" -o "$work/og-$name" >"$work/$name.counts" 2>"$work/$name.err"; then
    echo "FAIL $name: the bake under Oclgrind failed"; cat "$work/$name.err"; failures=$((failures + 1))
    continue
  fi
  # Oclgrind's device is a GPU (CL_DEVICE_TYPE_GPU): the launch policy's GPU branch, lanes 1.
  if ! grep -q '"lanes": 1,' "$work/og-$name/manifest.json"; then
    echo "FAIL $name: the bake under Oclgrind did not take the GPU branch (lanes 1)"
    failures=$((failures + 1))
  fi
  n=$(grep -c '^[^[:space:]]' "$work/$name.log" || true)
  reports=$((reports + n))
  if [ "$n" -ne 0 ] || [ -s "$work/$name.err" ]; then
    echo "FAIL $name: $n Oclgrind reports"; head -40 "$work/$name.log"; cat "$work/$name.err"
    failures=$((failures + 1))
  fi
  grep -o "Instructions executed for kernel '[a-z_0-9]*'" "$work/$name.counts" |
    sed "s/.*'\(.*\)'/\1/" >>"$work/executed"
  # The same bake on PoCL: every map bit for bit.
  HBAKE_CACHE_DIR="$work/cache-pocl" OCL_ICD_FILENAMES="${OCL_ICD_FILENAMES:-libpocl.so.2}" \
    "$hbaked" "${common[@]}" -o "$work/pocl-$name"
  maps=0
  for f in "$work/og-$name"/*.exr; do
    maps=$((maps + 1))
    if ! idiff -q -a -fail 0 -failpercent 0 "$f" "$work/pocl-$name/$(basename "$f")" >/dev/null; then
      echo "FAIL $name: $(basename "$f") differs from PoCL's"
      idiff -a -fail 0 "$f" "$work/pocl-$name/$(basename "$f")" | tail -5 || true
      failures=$((failures + 1))
    fi
  done
  echo "oclgrind-kernels: $name: $n reports, $(sort -u "$work/executed" | wc -l) kernels so far," \
    "$maps maps identical to PoCL's"
done
"$variants" "$work/src" | cut -f2 | tr ',' '\n' | sort -u >"$work/buildable"
sort -u "$work/executed" >"$work/executed.sorted"
missing=$(comm -23 "$work/buildable" "$work/executed.sorted" | grep -vx integrate_slopes || true)
if [ -n "$missing" ]; then
  echo "FAIL: kernels the engine can build that no run executed: $(echo "$missing" | tr '\n' ' ')"
  failures=$((failures + 1))
fi
echo "oclgrind-kernels: ${#runs[@]} bakes, $(wc -l <"$work/executed.sorted") of" \
  "$(wc -l <"$work/buildable") kernels executed (integrate_slopes: test-only path), $reports" \
  "Oclgrind reports, $failures failures, $(($(date +%s) - start)) s ($(oclgrind --version | grep -m1 Oclgrind))"
[ "$failures" -eq 0 ]
