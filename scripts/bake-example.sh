#!/usr/bin/env bash
# The main job: install dependencies, build, start the daemon with its embedded defaults
# (SQLite job store in ./var, every OpenCL device), bake the bundled example through it with the
# hbake client into ./out, and stop the daemon.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/build.sh --target hbaked hbake
data_dir="${HBAKE_DATA_DIR:-./var}"
mkdir -p "$data_dir"
rm -f "$data_dir/hbaked.port"
./build/release/server/hbaked serve --listen 127.0.0.1:0 --data-dir "$data_dir" &
daemon=$!
trap 'kill -TERM "$daemon" 2>/dev/null; wait "$daemon" 2>/dev/null || true' EXIT
for _ in $(seq 1 300); do [ -s "$data_dir/hbaked.port" ] && break; sleep 0.1; done
export HBAKE_SERVER="http://127.0.0.1:$(cat "$data_dir/hbaked.port")"
for _ in $(seq 1 300); do curl -fs "$HBAKE_SERVER/readyz" >/dev/null 2>&1 && break; sleep 0.1; done
./build/release/client/hbake submit examples/rocks.png --spec examples/rocks.json --wait --out out
