#!/usr/bin/env bash
# Slow clients against hbaked (issue 29): slowhttptest's slow bodies (-B) and slow readers (-X),
# 1000 connections each for SECONDS (default 30), with the daemon's default caps and with them
# off, beside a probe that asks a fresh GET /livez and an authenticated GET /v1/jobs every 50 ms
# from another loopback address. Rewrites docs/slow_clients.md.
#
#   bash bench/slow_clients.sh [SECONDS]
#
# Needs the release build (bash scripts/build.sh). Loopback only; every daemon it starts is
# stopped on exit and its data dir removed.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-30}
hbaked=build/release/server/hbaked
[ -x "$hbaked" ] || { echo "slow_clients.sh: $hbaked missing (bash scripts/build.sh)" >&2; exit 2; }
command -v slowhttptest >/dev/null || bash deploy/install-deps.sh
export OCL_ICD_FILENAMES=${OCL_ICD_FILENAMES:-libpocl.so.2}
export POCL_MAX_PTHREAD_COUNT=${POCL_MAX_PTHREAD_COUNT:-$(nproc)}
results=build/slow-clients
rm -rf "$results"; mkdir -p "$results"
work=$(mktemp -d)
daemon=""
cleanup() {
  if [ -n "$daemon" ]; then kill -TERM "$daemon" 2>/dev/null || true; wait "$daemon" 2>/dev/null || true; fi
  rm -rf "$work"
}
trap cleanup EXIT

data=$work/data
mkdir -p "$data"
attacker=$("$hbaked" token create --data-dir "$data" --name attacker --scope submit)
prober=$("$hbaked" token create --data-dir "$data" --name probe --scope read)

serve() {  # extra flags -> a daemon on a free port; sets $daemon and $port
  rm -f "$data/hbaked.port"
  "$hbaked" serve --listen 127.0.0.1:0 --data-dir "$data" --auth token --log-level warn "$@" \
    2>> "$results/daemon.log" &
  daemon=$!
  for _ in $(seq 1 300); do [ -s "$data/hbaked.port" ] && break; sleep 0.1; done
  port=$(cat "$data/hbaked.port")
  for _ in $(seq 1 300); do curl -fs "http://127.0.0.1:$port/livez" >/dev/null 2>&1 && break; sleep 0.1; done
}
stop() {
  kill -TERM "$daemon"; wait "$daemon" || true; daemon=""
}

# One job whose output the slow readers fetch: a 512² map's normal map as float EXR.
oiiotool --pattern noise:type=uniform:min=0:max=1 512x512 1 --blur 9x9 -d uint16 -o "$work/h.png"
serve
job=$(curl -fsS -H "Authorization: Bearer $attacker" -F "height=@$work/h.png" \
  -F 'spec={"outputs": ["normal"], "quality": "draft", "format": {"type": "float"}}' \
  "http://127.0.0.1:$port/v1/jobs" | python3 -c 'import json,sys; print(json.load(sys.stdin)["id"])')
for _ in $(seq 1 600); do
  state=$(curl -fsS -H "Authorization: Bearer $attacker" "http://127.0.0.1:$port/v1/jobs/$job" |
    python3 -c 'import json,sys; print(json.load(sys.stdin)["state"])')
  [ "$state" = succeeded ] && break
  case "$state" in failed|canceled) echo "slow_clients.sh: the job $state" >&2; exit 1 ;; esac
  sleep 0.2
done
file=normal.exr
file_bytes=$(curl -fsS -H "Authorization: Bearer $attacker" -o /dev/null -w '%{size_download}' \
  "http://127.0.0.1:$port/v1/jobs/$job/outputs/$file")
stop

runs=()
attack() {  # NAME MODE CAPS(default|off) -> results/NAME.{probe.json,slowhttptest.txt}
  local name=$1 mode=$2 caps=$3 flags=() url cmd
  [ "$caps" = off ] && flags=(--max-connections-per-ip 0 --max-requests-per-token 0)
  serve "${flags[@]}"
  if [ "$mode" = B ]; then
    url="http://127.0.0.1:$port/v1/jobs"
    cmd=(slowhttptest -B -c 1000 -r 500 -i 1 -x 10 -s 4096 -l "$seconds" -p 3 -u "$url")
  else
    url="http://127.0.0.1:$port/v1/jobs/$job/outputs/$file"
    cmd=(slowhttptest -X -c 1000 -r 200 -w 10 -y 20 -n 5 -z 32 -k 3 -l "$seconds" -p 3 -u "$url")
  fi
  echo "== $name: ${cmd[*]}"
  "${cmd[@]}" -j "$(printf 'x=1\r\nAuthorization: Bearer %s' "$attacker")" \
    > "$results/$name.slowhttptest.txt" 2>&1 &
  local attacker_pid=$!
  sleep 3  # the attack's connections open first
  python3 bench/slow_clients.py probe "$port" "$prober" "$((seconds - 6))" "$results/$name.probe.json"
  wait "$attacker_pid" || true
  stop
  runs+=("{\"name\": \"$name\", \"attack\": \"slowhttptest -$mode\", \"caps\": \"$caps\", \"command\": \"${cmd[*]} -j 'x=1\\\\r\\\\nAuthorization: Bearer TOKEN'\"}")
}
started=$(date -u +%Y-%m-%dT%H:%M:%SZ)
loadavg=$(cut -d' ' -f1-3 /proc/loadavg)
attack bodies-default B default
attack bodies-off B off
attack readers-default X default
attack readers-off X off

machine="$(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //'), $(nproc) cores"
( IFS=,; echo "{\"seconds\": $seconds, \"started\": \"$started\", \"commit\": \"$(git rev-parse --short=12 HEAD)\", \"loadavg\": \"$loadavg\", \"machine\": \"$machine\", \"file\": \"$file\", \"file_bytes\": $file_bytes, \"runs\": [${runs[*]}]}" ) > "$results/meta.json"
python3 bench/slow_clients.py report "$results" docs/slow_clients.md
cat docs/slow_clients.md
