#!/usr/bin/env bash
# Farm benchmarks (bench/cluster.py): tiny jobs/s and status latency with 1-3 daemons on one
# PostgreSQL, claim latency with 100,000 queued rows, a worker's death to its job running
# elsewhere. Starts its own PostgreSQL and daemons on loopback; rewrites the figures in
# docs/cluster.md. About 3 minutes on 2 cores.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/build.sh --target hbaked hbake_claim_bench
exec /usr/bin/python3 bench/cluster.py "$@"
