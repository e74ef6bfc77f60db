#!/usr/bin/env bash
# The main job: install dependencies, build, and bake the bundled example into ./out.
set -euo pipefail
cd "$(dirname "$0")/.."
bash deploy/install-deps.sh
cmake --preset release >/dev/null
cmake --build --preset release -j"$(nproc)" --target hbaked
export OCL_ICD_FILENAMES="${OCL_ICD_FILENAMES:-libpocl.so.2}"
./build/release/server/hbaked bake examples/rocks.png --spec examples/rocks.json --out out
