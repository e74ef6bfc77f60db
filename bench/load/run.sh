#!/usr/bin/env bash
# Load and fault runs against hbaked on loopback; rewrites docs/load.md and docs/load_rss.png.
#
#   bash bench/load/run.sh [--build] [--duration 10m] [--users 8] [--spawn-rate 1]
#        [--chaos-jobs 100] [--chaos-kills 20] [--seed 7]
#        [--leak-jobs 20000] [--leak-parallel 4] [--leak-time-limit 1500]
#        [--skip-locust] [--skip-chaos] [--skip-leak] [--results DIR] [--no-report] [--keep-data]
#
# (a) Locust headless for --duration against a fresh daemon, (b) chaos (kill -9 during N jobs),
# (c) the leak benchmark, then bench/load/report.py writes docs/load.md from the results folder
# (default build/load-results; a skipped step keeps its previous result there). Builds nothing
# unless --build is given. Every daemon it starts listens on 127.0.0.1 and is stopped on exit;
# its data dir is removed after its step unless --keep-data (the Locust one grows ~2 GB in 10 min).
# To load a deployment of your own, run Locust directly (bench/load/locustfile.py lists its knobs).
set -euo pipefail
cd "$(dirname "$0")/../.."

build=0 duration=10m users=8 spawn_rate=1 chaos_jobs=100 chaos_kills=20 seed=7
leak_jobs=20000 leak_parallel=4 leak_time_limit=1500
skip_locust=0 skip_chaos=0 skip_leak=0 report=1 keep_data=0
results=build/load-results
argv="$*"
while [ $# -gt 0 ]; do
  case "$1" in
    --build) build=1 ;;
    --duration) duration=$2; shift ;;
    --users) users=$2; shift ;;
    --spawn-rate) spawn_rate=$2; shift ;;
    --chaos-jobs) chaos_jobs=$2; shift ;;
    --chaos-kills) chaos_kills=$2; shift ;;
    --seed) seed=$2; shift ;;
    --leak-jobs) leak_jobs=$2; shift ;;
    --leak-parallel) leak_parallel=$2; shift ;;
    --leak-time-limit) leak_time_limit=$2; shift ;;
    --skip-locust) skip_locust=1 ;;
    --skip-chaos) skip_chaos=1 ;;
    --skip-leak) skip_leak=1 ;;
    --results) results=$2; shift ;;
    --no-report) report=0 ;;
    --keep-data) keep_data=1 ;;
    -h|--help) sed -n '2,14p' "$0"; exit 0 ;;
    *) echo "run.sh: unknown argument $1" >&2; exit 2 ;;
  esac
  shift
done

if [ "$build" = 1 ]; then
  cmake --preset release >/dev/null
  cmake --build --preset release -j"$(nproc)" --target hbaked hbake
fi
hbaked=build/release/server/hbaked
[ -x "$hbaked" ] || { echo "run.sh: $hbaked missing (pass --build)" >&2; exit 2; }
export OCL_ICD_FILENAMES=${OCL_ICD_FILENAMES:-libpocl.so.2}
export POCL_MAX_PTHREAD_COUNT=${POCL_MAX_PTHREAD_COUNT:-$(nproc)}
py=/usr/bin/python3
mkdir -p "$results"
cache=build/load-cache

daemon="" sampler=""
cleanup() {
  [ -n "$sampler" ] && kill "$sampler" 2>/dev/null || true
  if [ -n "$daemon" ]; then kill -TERM "$daemon" 2>/dev/null || true; wait "$daemon" 2>/dev/null || true; fi
}
trap cleanup EXIT
stamp() {  # step name -> results/STEP.run.json (when, commit, load, parameters)
  local step=$1; shift
  STEP="$step" ARGV="$argv" EXTRA="$*" $py - "$results/$step.run.json" <<'PY'
import json, os, subprocess, sys, time, datetime
def git(*a):
    return subprocess.run(["git", *a], capture_output=True, text=True).stdout.strip()
doc = {"step": os.environ["STEP"], "argv": os.environ["ARGV"],
       "params": dict(kv.split("=", 1) for kv in os.environ["EXTRA"].split()),
       "started": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
       "commit": git("rev-parse", "--short=12", "HEAD"),
       "dirty": bool(git("status", "--porcelain", "--untracked-files=no")),
       "loadavg_start": open("/proc/loadavg").read().split()[:3]}
json.dump(doc, open(sys.argv[1], "w"), indent=1)
PY
}
finish() {  # add the end's load average
  $py - "$results/$1.run.json" <<'PY'
import json, sys, datetime
d = json.load(open(sys.argv[1]))
d["loadavg_end"] = open("/proc/loadavg").read().split()[:3]
d["finished"] = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
json.dump(d, open(sys.argv[1], "w"), indent=1)
PY
}

if [ "$skip_locust" = 0 ]; then
  echo "== expected hashes (one-shot bakes, cached in $cache)"
  $py bench/load/hbload.py prepare "$cache" "$hbaked"
  stamp locust duration="$duration" users="$users" spawn_rate="$spawn_rate" seed="$seed"
  data="$results/locust-data"; rm -rf "$data"; mkdir -p "$data"
  $hbaked serve --listen 127.0.0.1:0 --data-dir "$data" 2> "$results/locust-daemon.log" &
  daemon=$!
  for _ in $(seq 1 300); do [ -s "$data/hbaked.port" ] && break; sleep 0.1; done
  host="http://127.0.0.1:$(cat "$data/hbaked.port")"
  for _ in $(seq 1 300); do curl -fs "$host/readyz" >/dev/null 2>&1 && break; sleep 0.1; done
  # RSS and load average of the daemon every 2 s while Locust runs.
  ( t0=$(date +%s.%N); echo "seconds,rss_kb,load1" > "$results/locust_rss.csv"
    while kill -0 "$daemon" 2>/dev/null; do
      rss=$(awk '/^VmRSS:/ {print $2}' "/proc/$daemon/status" 2>/dev/null || true)
      now=$(date +%s.%N); l1=$(cut -d' ' -f1 /proc/loadavg)
      [ -n "$rss" ] && echo "$(awk -v a="$now" -v b="$t0" 'BEGIN{printf "%.1f", a-b}'),$rss,$l1" >> "$results/locust_rss.csv"
      sleep 2
    done ) &
  sampler=$!
  echo "== locust: $users users for $duration against $host"
  set +e
  HBAKE_LOAD_CACHE="$cache" HBAKED="$hbaked" HBAKE_LOAD_SEED="$seed" \
    HBAKE_LOAD_RESULT="$results/locust.json" \
    locust -f bench/load/locustfile.py --headless --host "$host" -u "$users" -r "$spawn_rate" \
      --run-time "$duration" --stop-timeout 600 --only-summary --csv "$results/locust" \
      --loglevel WARNING > "$results/locust.log" 2>&1
  locust_rc=$?
  set -e
  tail -n 40 "$results/locust.log"
  kill -TERM "$daemon"; daemon_rc=0; wait "$daemon" || daemon_rc=$?; daemon=""
  kill "$sampler" 2>/dev/null || true; sampler=""
  echo "{\"locust_rc\": $locust_rc, \"daemon_rc\": $daemon_rc}" > "$results/locust.rc.json"
  finish locust
  [ "$keep_data" = 1 ] || rm -rf "$data"
fi

if [ "$skip_chaos" = 0 ]; then
  echo "== chaos: $chaos_jobs jobs, $chaos_kills kills, seed $seed"
  stamp chaos jobs="$chaos_jobs" kills="$chaos_kills" seed="$seed"
  $py bench/load/chaos.py --hbaked "$hbaked" --out "$results" --cache "$cache" \
    --jobs "$chaos_jobs" --kills "$chaos_kills" --seed "$seed" || echo "chaos: FAILED (see $results/chaos.json)"
  finish chaos
  [ "$keep_data" = 1 ] || rm -rf "$results/chaos-data"
fi

if [ "$skip_leak" = 0 ]; then
  echo "== leak: $leak_jobs tiny jobs, $leak_parallel clients"
  stamp leak jobs="$leak_jobs" parallel="$leak_parallel" time_limit="$leak_time_limit"
  $py bench/load/leak.py --hbaked "$hbaked" --out "$results" --jobs "$leak_jobs" \
    --parallel "$leak_parallel" --time-limit "$leak_time_limit" || echo "leak: jobs failed (see $results/leak.json)"
  finish leak
  [ "$keep_data" = 1 ] || rm -rf "$results/leak-data"
fi

if [ "$report" = 1 ]; then
  $py bench/load/report.py --results "$results" --doc docs/load.md --plot docs/load_rss.png
fi
