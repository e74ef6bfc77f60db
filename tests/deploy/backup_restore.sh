#!/usr/bin/env bash
# Backup and restore of a one-machine data dir (SQLite store), with the commands of
# docs/deploy.md "Backup and restore": a daemon with a token and two finished jobs is backed up
# while it runs (sqlite3 .backup of both databases, then the job folders), the data dir is
# destroyed, the backup is put back, and a daemon on it serves the same jobs, the same files
# (SHA-256) and the same token.
# Usage: tests/deploy/backup_restore.sh HBAKED HBAKE HEIGHT_MAP
set -euo pipefail
hbaked=${1:?usage: backup_restore.sh HBAKED HBAKE HEIGHT_MAP} hbake=${2:?} height=${3:?}
work=$(mktemp -d "${TMPDIR:-/tmp}/hbake-backup.XXXXXX")
data=$work/data backup=$work/backup
pid=""
stop_daemon() {
  if [ -n "$pid" ]; then
    kill -TERM "$pid" 2>/dev/null || true
    wait "$pid" 2>/dev/null || true
    pid=""
  fi
}
trap 'stop_daemon; rm -rf "$work"' EXIT
fail() {
  echo "backup_restore: FAIL: $*" >&2
  tail -n 20 "$work/daemon.log" "$work/client.log" >&2 2>/dev/null || true
  exit 1
}

start_daemon() {
  rm -f "$work/port"
  "$hbaked" serve --listen 127.0.0.1:0 --port-file "$work/port" --data-dir "$data" \
    --auth token 2>>"$work/daemon.log" &
  pid=$!
  for _ in $(seq 1 600); do
    if [ -s "$work/port" ]; then
      url=http://127.0.0.1:$(cat "$work/port")
      if "$hbake" --server "$url" --token "$token" devices >/dev/null 2>&1; then return 0; fi
    fi
    kill -0 "$pid" 2>/dev/null || fail "the daemon exited: $(tail -n 5 "$work/daemon.log")"
    sleep 0.1
  done
  fail "the daemon did not answer in 60 s"
}

# What a client sees of the jobs: id, state and each output's file and SHA-256, sorted.
jobs_seen() {
  /usr/bin/python3 - "$url" "$token" <<'PY'
import json, sys, urllib.request
url, token = sys.argv[1], sys.argv[2]
def get(path):
    req = urllib.request.Request(url + path, headers={"Authorization": "Bearer " + token})
    with urllib.request.urlopen(req, timeout=30) as r:
        return json.load(r)
for j in sorted(get("/v1/jobs?limit=500")["jobs"], key=lambda j: j["id"]):
    job = get("/v1/jobs/" + j["id"])
    outs = " ".join(o["file"] + "=" + o["sha256"] for o in job.get("outputs", []))
    print(job["id"], job["state"], outs)
PY
}

mkdir -p "$data"
token=$("$hbaked" token create --data-dir "$data" --name backup-test --tenant studio \
  2>>"$work/daemon.log")
start_daemon
for outputs in ao normal,shadowed_normal; do
  "$hbake" --server "$url" --token "$token" submit "$height" --outputs "$outputs" \
    --quality draft --wait --out "$work/first-$outputs" >/dev/null 2>>"$work/client.log" ||
    fail "a bake before the backup failed"
done
before=$(jobs_seen)
[ "$(printf '%s\n' "$before" | grep -c ' succeeded ')" = 2 ] || fail "not 2 jobs succeeded: $before"

# The backup, the daemon running (docs/deploy.md): the databases first, then the folders.
mkdir -p "$backup"
sqlite3 "$data/jobs.sqlite" ".backup '$backup/jobs.sqlite'"
sqlite3 "$data/tokens.sqlite" ".backup '$backup/tokens.sqlite'"
cp -a "$data/jobs" "$backup/jobs"
stop_daemon

# Destroyed, then restored with no daemon on it.
rm -rf "$data"
mkdir -p "$data"
cp -a "$backup/jobs.sqlite" "$backup/tokens.sqlite" "$backup/jobs" "$data/"
start_daemon
after=$(jobs_seen)
[ "$after" = "$before" ] || fail "the restored jobs differ: before
$before
after
$after"
# The files themselves, as a client downloads them.
for id in $(printf '%s\n' "$after" | cut -d' ' -f1); do
  "$hbake" --server "$url" --token "$token" fetch "$id" --out "$work/restored-$id" \
    >/dev/null 2>>"$work/client.log" ||
    fail "fetch $id after the restore"
  for pair in $(printf '%s\n' "$after" | grep "^$id " | cut -d' ' -f3-); do
    file=${pair%%=*} sum=${pair#*=}
    got=$(sha256sum "$work/restored-$id/$file" | cut -d' ' -f1)
    [ "$got" = "$sum" ] || fail "$id/$file: $got after the restore, $sum before"
  done
done
# And the restored daemon still bakes.
"$hbake" --server "$url" --token "$token" submit "$height" --outputs ao --quality draft --wait \
  --out "$work/after" >/dev/null 2>>"$work/client.log" || fail "a bake after the restore failed"
echo "backup_restore: 2 jobs, their files and the token came back; a new bake succeeded"
