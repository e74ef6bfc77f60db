#!/usr/bin/env bash
# Schemathesis (PyPI, installed by deploy/install-deps.sh into $HBAKE_TOOLS) against a live daemon
# with --auth token: cases generated from GET /v1/openapi.json, bounded in count. Fails on any
# 5xx, on a status code, content type, header or body the document does not allow.
# Usage: tests/schemathesis.sh HBAKED [max examples per operation, default 20]
set -euo pipefail
hbaked=$1
examples=${2:-20}
st=${HBAKE_TOOLS:-/opt/hbake/tools}/bin/st
[ -x "$st" ] || { echo "schemathesis is not installed at $st (run deploy/install-deps.sh)"; exit 1; }
data=$(mktemp -d)
daemon=
trap '[ -n "$daemon" ] && kill -TERM "$daemon" 2>/dev/null; wait 2>/dev/null; rm -rf "$data"' EXIT
token=$("$hbaked" token create --data-dir "$data" --name schemathesis --scope admin 2>/dev/null)
"$hbaked" serve --listen 127.0.0.1:0 --data-dir "$data" --auth token --max-pixels 65536 \
  --max-queue 200 2> "$data/daemon.log" &
daemon=$!
for _ in $(seq 1 300); do [ -s "$data/hbaked.port" ] && break; sleep 0.1; done
port=$(cat "$data/hbaked.port")
base="http://127.0.0.1:$port"
for _ in $(seq 1 300); do curl -fs "$base/readyz" >/dev/null && break; sleep 0.1; done
status=0
"$st" run "$base/v1/openapi.json" --url "$base" -H "Authorization: Bearer $token" \
  --checks not_a_server_error,status_code_conformance,content_type_conformance,response_headers_conformance,response_schema_conformance \
  --max-examples "$examples" --request-timeout 30 --generation-deterministic --no-color || status=$?
kill -0 "$daemon" 2>/dev/null || { echo "the daemon died:"; tail -20 "$data/daemon.log"; exit 1; }
exit "$status"
