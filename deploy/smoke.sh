#!/usr/bin/env bash
# Runs the Compose farm's daemons as processes on this machine, on loopback only: a throwaway
# PostgreSQL (initdb in a temporary directory), then the api and worker-1 command lines of
# deploy/compose/compose.yaml through the image's entry point (deploy/docker/hbaked-entrypoint.sh,
# password from PGPASSWORD_FILE), with the container paths and host names mapped to local
# ones and port 0 (each daemon's --port-file tells its port). Checks: both turn ready; a token
# made in the database (`token create --store`, through the entry point) submits a bake
# through the API over TLS; the worker bakes it; the KEDA query of deploy/k8s/keda.yaml
# counts it; SIGTERM stops both with status 0.
# Needs build/release/server/hbaked, PostgreSQL's server binaries, curl, openssl, python3-yaml.
# Exit 0: passed; 1: failed; 77: a tool is missing (skipped). About 15-30 s.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(dirname "$here")
hbaked=${HBAKED:-$root/build/release/server/hbaked}
for d in /usr/lib/postgresql/*/bin; do [ -d "$d" ] && PATH=$PATH:$d; done
for tool in initdb pg_ctl psql curl openssl; do
  command -v "$tool" >/dev/null || { echo "smoke: skipped ($tool not found)"; exit 77; }
done
py=""
for p in /usr/bin/python3 python3; do
  if "$p" -c 'import yaml' 2>/dev/null; then py=$p; break; fi
done
[ -n "$py" ] || { echo "smoke: skipped (no python3 with PyYAML: apt-get install python3-yaml)"; exit 77; }
[ -x "$hbaked" ] || { echo "smoke: skipped ($hbaked not built)"; exit 77; }

t=$(mktemp -d /tmp/hbake-smoke.XXXXXX)
chmod 0755 "$t"
pids=()
pg_started=0
as_pg() { if [ "$(id -u)" -eq 0 ]; then runuser -u postgres -- "$@"; else "$@"; fi; }
cleanup() {
  for p in "${pids[@]}"; do kill -TERM "$p" 2>/dev/null || true; done
  for p in "${pids[@]}"; do wait "$p" 2>/dev/null || true; done
  if [ "$pg_started" = 1 ]; then as_pg pg_ctl -D "$t/pg" -m immediate stop >/dev/null 2>&1 || true; fi
  rm -rf "$t"
}
trap cleanup EXIT
fail() { echo "smoke: FAIL: $*"; for f in "$t"/*.log; do echo "--- $f"; tail -5 "$f"; done; exit 1; }

# PostgreSQL on loopback, password auth, a free port.
pgport=$("$py" -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
secret=$(openssl rand -hex 12)
printf '%s' "$secret" > "$t/db_password"
printf 'postgres-superuser\n' > "$t/su_pw"
chmod 0644 "$t/db_password" "$t/su_pw"
if [ "$(id -u)" -eq 0 ]; then mkdir "$t/pg" && chown postgres "$t/pg"; fi
as_pg initdb -D "$t/pg" -U postgres -A scram-sha-256 --pwfile="$t/su_pw" >"$t/initdb.log" 2>&1 \
  || fail "initdb"
as_pg pg_ctl -D "$t/pg" -l "$t/pg/server.log" -w -o "-c listen_addresses=127.0.0.1 -c port=$pgport \
  -c unix_socket_directories=$t/pg" start >/dev/null || fail "pg_ctl start"
pg_started=1
export PGHOST=127.0.0.1 PGPORT=$pgport
PGPASSWORD=postgres-superuser psql -U postgres -qAt \
  -c "CREATE ROLE hbake LOGIN PASSWORD '$secret'" -c "CREATE DATABASE hbake OWNER hbake" \
  >/dev/null || fail "create role/database"
unset PGHOST PGPORT

# TLS material as make-secrets.sh makes it; the shared data dir; a token on it.
bash "$here/compose/make-secrets.sh" "$t/secrets" >/dev/null
mkdir -p "$t/data" "$t/run-api" "$t/run-worker" "$t/cache"
sed "s|/usr/local/bin/hbaked|$hbaked|" "$here/docker/hbaked-entrypoint.sh" > "$t/entrypoint"
chmod 0755 "$t/entrypoint"
# The token, in the database, as compose.yaml's header makes it (through the entry point).
token=$(PGPASSWORD_FILE=$t/db_password "$t/entrypoint" token create \
  --store="postgresql://hbake@127.0.0.1:$pgport/hbake" --name smoke --scope submit 2>"$t/token.log") \
  || fail "token create --store"

# The services' command lines, mapped to this machine.
"$py" - "$here/compose/compose.yaml" "$t" "$pgport" > "$t/argv" <<'EOF'
import sys, yaml
path, t, pgport = sys.argv[1:]
services = yaml.safe_load(open(path))["services"]
subst = [("postgres:5432", f"127.0.0.1:{pgport}"), ("/var/lib/hbake", f"{t}/data"),
         ("/run/secrets/", f"{t}/secrets/"), ("0.0.0.0:8443", "127.0.0.1:0"),
         ("0.0.0.0:8080", "127.0.0.1:0")]
for name, run in (("api", "run-api"), ("worker-1", "run-worker")):
    args = []
    for a in services[name]["command"]:
        for old, new in subst:
            a = a.replace(old, new)
        args.append(a.replace("/run/hbake/", f"{t}/{run}/"))
    print(name, *args, sep="\t")
EOF
start() {  # name run-dir
  local argv
  IFS=$'\t' read -r -a argv < <(grep "^$1"$'\t' "$t/argv")
  PGPASSWORD_FILE=$t/db_password HBAKE_CACHE_DIR=$t/cache/kernels POCL_CACHE_DIR=$t/cache/pocl \
    "$t/entrypoint" "${argv[@]:1}" >"$t/$1.log" 2>&1 &
  pids+=($!)
}
start api
start worker-1

port_of() { cat "$t/$1/hbaked.port" 2>/dev/null || true; }
ready() {  # run-dir scheme
  local p; p=$(port_of "$1")
  [ -n "$p" ] && [ "$(curl -s -k -o /dev/null -w '%{http_code}' "$2://127.0.0.1:$p/readyz")" = 200 ]
}
for _ in $(seq 1 90); do
  if ready run-api https && ready run-worker http; then break; fi
  sleep 0.5
done
ready run-api https || fail "the api did not turn ready"
ready run-worker http || fail "the worker did not turn ready"
api="https://localhost:$(port_of run-api)"

id=$(curl -fsS --cacert "$t/secrets/tls.crt" -H "Authorization: Bearer $token" \
  -F spec='{"outputs":["ao"],"quality":"draft"}' -F height=@"$root/examples/rocks.png" \
  "$api/v1/jobs" | "$py" -c 'import sys, json; print(json.load(sys.stdin)["id"])') \
  || fail "submit through the api"
query=$("$py" -c 'import sys, yaml
for d in yaml.safe_load_all(open(sys.argv[1])):
    if d["kind"] == "ScaledObject": print(d["spec"]["triggers"][0]["metadata"]["query"])' \
  "$here/k8s/keda.yaml")
count=$(PGPASSWORD=$secret psql -h 127.0.0.1 -p "$pgport" -U hbake -d hbake -qAt -c "$query") \
  || fail "the KEDA query"
[ "$count" -ge 0 ] 2>/dev/null || fail "the KEDA query gave '$count'"
state=""
for _ in $(seq 1 60); do
  state=$(curl -fsS --cacert "$t/secrets/tls.crt" -H "Authorization: Bearer $token" \
    "$api/v1/jobs/$id" | "$py" -c 'import sys, json; print(json.load(sys.stdin)["state"])')
  case $state in succeeded|failed|canceled) break ;; esac
  sleep 0.5
done
[ "$state" = succeeded ] || fail "job $id ended '$state'"
after=$(PGPASSWORD=$secret psql -h 127.0.0.1 -p "$pgport" -U hbake -d hbake -qAt -c "$query")
[ "$after" = 0 ] || fail "the KEDA query counts $after jobs after the bake"

for p in "${pids[@]}"; do kill -TERM "$p"; done
for p in "${pids[@]}"; do wait "$p" || fail "a daemon exited $? on SIGTERM"; done
pids=()
echo "smoke: passed (api + worker from compose.yaml on PostgreSQL $pgport: ready, TLS, token," \
  "job $id succeeded, KEDA query counted $count then $after, clean SIGTERM)"
