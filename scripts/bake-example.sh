#!/usr/bin/env bash
# The main job: install dependencies, build, and bake the bundled example into ./out.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/build.sh --target hbaked
./build/release/server/hbaked bake examples/rocks.png --spec examples/rocks.json --out out
