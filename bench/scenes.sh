#!/usr/bin/env bash
# Scenes (METHOD 9) measured: bakes the accuracy map set at 1024² and 2048² with each scene of
# docs/scenes.md (and the hemisphere-everything and normal-only bakes beside them, same run),
# times them (median of 3), and measures the shading error under each scene's own lights against
# exact-horizon ground truth at a fixed sample of texels (scene 4's shadow map: against the
# exact visibility of the sun's disk); rewrites docs/scenes.md and docs/scenes.png. About 15
# minutes per size on 2 cores (--sizes 1024 for one). BUILD_DIR selects the build (default
# build/release); extra arguments go to hbake_scenes (e.g. --sizes 256 --maps noise for a smoke
# test, with SCENES_MD=/tmp/scenes.md SCENES_PNG=/tmp/scenes.png to leave docs/ alone).
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD_DIR="${BUILD_DIR:-build/release}"
if [[ "$BUILD_DIR" == build/release ]]; then source scripts/build.sh --target hbake_scenes; fi
export OCL_ICD_FILENAMES="${OCL_ICD_FILENAMES:-libpocl.so.2}"
export POCL_MAX_PTHREAD_COUNT="${POCL_MAX_PTHREAD_COUNT:-$(nproc)}"
out="$BUILD_DIR/bench/scenes"
md="${SCENES_MD:-docs/scenes.md}"
png="${SCENES_PNG:-docs/scenes.png}"
"$BUILD_DIR/bench/hbake_scenes" --out "$out" "$@"
/usr/bin/python3 bench/scenes_report.py "$out" "$md" "$png"
echo "wrote $md and $png" >&2
