#!/usr/bin/env bash
# Makes the secrets deploy/compose/compose.yaml reads, in deploy/compose/secrets/ (or $1):
#   db_password   a random PostgreSQL password (the postgres service and every hbaked)
#   tls.crt/.key  a self-signed certificate for the API on https://localhost:8443
# Existing files are kept. Compose bind-mounts file secrets with their host owner and mode,
# and the containers read them as uid 10001 (hbaked) and 999 (postgres): the files are
# world-readable (0644) inside a directory only you can enter (0700). On a shared host,
# chown/setfacl them for those uids instead.
set -euo pipefail
dir=${1:-"$(dirname "$0")/secrets"}
install -d -m 0700 "$dir"
if [ ! -s "$dir/db_password" ]; then
  (umask 022; openssl rand -hex 24 > "$dir/db_password")
  echo "make-secrets: wrote $dir/db_password"
fi
if [ ! -s "$dir/tls.key" ] || [ ! -s "$dir/tls.crt" ]; then
  (umask 022; openssl req -x509 -newkey ec -pkeyopt ec_paramgen_curve:P-256 -nodes \
      -keyout "$dir/tls.key" -out "$dir/tls.crt" -days 825 -subj "/CN=localhost" \
      -addext "subjectAltName=DNS:localhost,IP:127.0.0.1" 2>/dev/null)
  chmod 0644 "$dir/tls.key"
  echo "make-secrets: wrote $dir/tls.crt and $dir/tls.key" \
    "(self-signed; clients: --ca-cert $dir/tls.crt)"
fi
