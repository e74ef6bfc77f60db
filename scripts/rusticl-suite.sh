#!/usr/bin/env bash
# The device and golden tests on Mesa's rusticl (issue 27 item 1): a stated subset, run against
# the same references and tolerances as on PoCL, with rusticl the only OpenCL implementation the
# loader sees, so the tests' device selector ("any": the first GPU, else the first device) can
# only open rusticl:0. The loader is pointed at rusticl's ICD alone (OCL_ICD_VENDORS=its .icd
# file; Debian's ocl-icd 2.3.1 ignored OCL_ICD_FILENAMES here, see docs/numerics.md).
#
# The subset covers every kernel the engine builds (16: pad_heights, compute_normals,
# zero_floats, finalize_maps in every bake; column_strips(_transposed), sweep_horizons,
# sweep_integrate, sweep_horizon_map; march_integrate, march_horizon_map; curvature_map,
# cavity_map; bounce_gather, bounce_apply; integrate_slopes, the test-only path), both horizon
# passes, every output map (normal, shadowed_normal, ao, bent_normal in the hard-case catalog;
# horizon, rnm, curvature, cavity, shadow, the bounce maps in their own tests), wrap and clamp,
# lanes 1 (rusticl's own width: CL_DEVICE_PREFERRED_VECTOR_WIDTH_FLOAT 1) and lanes 2-16 where a
# test asks for them, and the launch policy's GPU branch.
# Usage: scripts/rusticl-suite.sh HBAKED DEVICE_TESTS DEVICE_SWEEP_TESTS GOLDEN_TESTS
# Exit: 0 all passed; 1 a failure (or a listed test that no longer exists); 77 no rusticl (skip).
set -euo pipefail
hbaked=${1:?usage: rusticl-suite.sh HBAKED DEVICE_TESTS DEVICE_SWEEP_TESTS GOLDEN_TESTS}
device_tests=${2:?} sweep_tests=${3:?} golden_tests=${4:?}

icd=""
for f in /etc/OpenCL/vendors/rusticl.icd /usr/local/etc/OpenCL/vendors/rusticl.icd; do
  if [ -f "$f" ]; then icd=$f; break; fi
done
if [ -z "$icd" ]; then
  echo "rusticl-suite: SKIP: no rusticl.icd (mesa-opencl-icd; deploy/install-deps.sh installs it)"
  exit 77
fi
export OCL_ICD_VENDORS=$icd RUSTICL_ENABLE=llvmpipe
unset OCL_ICD_FILENAMES

# The only device must be rusticl's: otherwise the tests below would prove nothing about it.
devices=$("$hbaked" devices 2>/dev/null | grep -v '^MESA' || true)
if [ "$(printf '%s\n' "$devices" | cut -f1)" != "rusticl:0" ]; then
  echo "rusticl-suite: FAIL: with $icd alone the devices are not exactly rusticl:0:"
  printf '%s\n' "${devices:-(none)}"
  exit 1
fi
echo "rusticl-suite: $devices"

device_subset=(
  # normals, rnm (finalize), integrate_slopes against the double-precision reference
  DeviceExact.FlatMapIsExactForAnyDirectionCount
  DeviceExact.TiltedPlaneWithClampGivesTheNormal
  DeviceExact.IntegrationMatchesDoubleReferenceOnHardHorizons
  DeviceExact.ShadowedRnmBakeAgreesWithTheReference
  DeviceReference.FineMarchMatchesExactHorizons
  # the horizon map, both passes and the exact path
  EveryAlgorithm/HorizonMap.EqualsTheJobsExactHorizons/sweep
  EveryAlgorithm/HorizonMap.EqualsTheJobsExactHorizons/march
  Curvature.DeviceMatchesTheReference
  Cavity.DeviceMatchesTheReference
  # a fixed light's shadow map, the scene fit, the bounce
  SceneShadow.DeviceAlgorithmsAgreeWithTheExactPath
  Maps/SceneSweepFit.MatchesTheBruteForceFit/groove_clamp
  BounceTest.DeviceBounceMatchesTheReference
  # lanes 1 against 2, 4, 8, 16; chunking; seamless wrap; odd and tiny sizes
  Engine.LanePackedAndScalarMarchAgree
  Engine.ChunkingDoesNotChangeResults
  Engine.WrapOutputIsSeamless
  Engine.TinyAndThinMapsBake
  # the launch policy's GPU branch bakes every map as the CPU branch does
  LaunchPolicy.GpuBranchBakesEveryMapBitForBitAsTheCpuBranch
)
sweep_subset=(
  DeviceSweep.HeightsAreLaidOutOnTheDeviceAsTheLayoutStates
  DeviceSweep.RowProfilesEqualBruteForceMaximumExactly
  DeviceSweep.MapsMatchReference
  DeviceSweep.FlatAndTiltedPlaneAreExact
)
golden_subset=(
  # normal, shadowed_normal, ao, bent_normal vs the CPU reference, wrap and clamp, the catalog's
  # tolerances; the constant maps and the horizon map exactly flat (march)
  Algorithms/HardCases.EveryCaseIsSoundAndAgreesWithTheReference/sweep
  Algorithms/HardCases.EveryCaseIsSoundAndAgreesWithTheReference/march
  Algorithms/HardCases.ConstantMapsAreExactlyFlat/march
  Algorithms/Invariants.WrapMapsContinueAcrossTheirEdgesAsInside/sweep
  Algorithms/Invariants.WrapMapsContinueAcrossTheirEdgesAsInside/march
)

failures=0 total=0
start=$(date +%s)
run_subset() {
  local binary=$1
  shift
  local listed filter="" name
  # Every listed test must exist (a renamed one would otherwise drop out silently).
  listed=$("$binary" --gtest_list_tests | awk '/^[^ ]/ {suite=$1} /^  / {print suite $1}')
  for name in "$@"; do
    if ! grep -qxF "$name" <<<"$listed"; then
      echo "rusticl-suite: FAIL: $(basename "$binary") has no test $name"
      failures=$((failures + 1))
    fi
    filter+="${filter:+:}$name"
  done
  local log rc=0 t0=$SECONDS
  log=$(mktemp)
  "$binary" --gtest_filter="$filter" --gtest_brief=1 >"$log" 2>&1 || rc=$?
  grep -v '^MESA: warning' "$log" || true
  local passed
  passed=$(sed -n 's/^\[  PASSED  \] \([0-9]*\) tests\?\./\1/p' "$log")
  rm -f "$log"
  if [ "$rc" -ne 0 ] || [ "${passed:-0}" -ne $# ]; then
    echo "rusticl-suite: FAIL: $(basename "$binary"): rc $rc, ${passed:-0} of $# passed"
    failures=$((failures + 1))
  fi
  total=$((total + $#))
  echo "rusticl-suite: $(basename "$binary"): ${passed:-0} of $# passed on rusticl:0, $((SECONDS - t0)) s"
}
run_subset "$device_tests" "${device_subset[@]}"
run_subset "$sweep_tests" "${sweep_subset[@]}"
run_subset "$golden_tests" "${golden_subset[@]}"
echo "rusticl-suite: $total tests on rusticl:0 ($(printf '%s' "$devices" | cut -f3)), $failures failures, $(($(date +%s) - start)) s"
[ "$failures" -eq 0 ]
