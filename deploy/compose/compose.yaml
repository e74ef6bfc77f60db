# A farm on one Docker host (docs/deploy.md, "Containers"): PostgreSQL 15, one API daemon
# (https://localhost:8443) and two PoCL workers, sharing one data dir (a named volume).
#
#   bash deploy/compose/make-secrets.sh            # secrets/db_password, secrets/tls.{crt,key}
#   docker compose -f deploy/compose/compose.yaml build
#   docker compose -f deploy/compose/compose.yaml run --rm api token create \
#       --store=postgresql://hbake@postgres:5432/hbake --name laptop --scope submit > laptop.token
#   docker compose -f deploy/compose/compose.yaml up -d
#   HBAKE_TOKEN=$(cat laptop.token) hbake --server https://localhost:8443 \
#       --ca-cert deploy/compose/secrets/tls.crt submit examples/rocks.png --wait --out out
# Tokens live in the database (table tokens) with a PostgreSQL store, so every daemon knows
# them; `run` starts postgres first (depends_on), and the first daemon or token command creates
# the schema, the token table with it.
#
# NVIDIA workers instead of PoCL: add -f deploy/compose/compose.gpu.yaml.
# The database password reaches hbaked as libpq's PGPASSWORD, read from the db_password secret
# by the image's entry point (PGPASSWORD_FILE); the --store URL carries no password.

x-hbaked: &hbaked
  image: hbake:pocl
  build:
    context: ../..
    dockerfile: deploy/docker/Dockerfile
    target: pocl
  init: true
  restart: unless-stopped
  # SIGTERM drains for --drain-seconds (10); Docker's default grace (10 s) would cut it short.
  stop_signal: SIGTERM
  stop_grace_period: 30s
  environment:
    PGPASSWORD_FILE: /run/secrets/db_password
  secrets:
    - db_password
  volumes:
    - hbake-data:/var/lib/hbake
  depends_on:
    postgres:
      condition: service_healthy

services:
  postgres:
    image: postgres:15
    restart: unless-stopped
    environment:
      POSTGRES_USER: hbake
      POSTGRES_DB: hbake
      POSTGRES_PASSWORD_FILE: /run/secrets/db_password
    secrets:
      - db_password
    volumes:
      - pgdata:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD", "pg_isready", "-U", "hbake", "-d", "hbake"]
      interval: 5s
      timeout: 3s
      retries: 10
      start_period: 10s

  api:
    <<: *hbaked
    command:
      - --role=api
      - --store=postgresql://hbake@postgres:5432/hbake
      - --listen=0.0.0.0:8443
      - --data-dir=/var/lib/hbake
      - --auth=token
      - --tls-cert=/run/secrets/tls.crt
      - --tls-key=/run/secrets/tls.key
      - --port-file=/run/hbake/hbaked.port
      - --drain-seconds=10
    environment:
      PGPASSWORD_FILE: /run/secrets/db_password
      HBAKE_HEALTH_URL: https://127.0.0.1:8443/livez
    secrets:
      - db_password
      - tls.crt
      - tls.key
    ports:
      # This machine only; drop "127.0.0.1:" to serve other machines (token auth and TLS are on).
      - "127.0.0.1:8443:8443"
    healthcheck:
      # Ready: not draining and the store answers.
      test: ["CMD", "curl", "-fsSk", "-o", "/dev/null", "https://127.0.0.1:8443/readyz"]
      interval: 10s
      timeout: 3s
      retries: 3
      start_period: 20s

  worker-1: &worker
    <<: *hbaked
    command:
      - --role=worker
      - --store=postgresql://hbake@postgres:5432/hbake
      - --listen=0.0.0.0:8080
      - --data-dir=/var/lib/hbake
      - --auth=token
      - --devices=all
      - --port-file=/run/hbake/hbaked.port
      - --drain-seconds=10
    # Workers serve /livez, /readyz and /metrics only; no port is published.
    healthcheck:
      # Ready: devices up, kernels built (the first start compiles them: start_period).
      test: ["CMD", "curl", "-fsS", "-o", "/dev/null", "http://127.0.0.1:8080/readyz"]
      interval: 10s
      timeout: 3s
      retries: 3
      start_period: 120s

  worker-2: *worker

volumes:
  # The data dir every daemon shares: inputs and outputs (the queue and tokens are in pgdata).
  hbake-data:
  pgdata:

secrets:
  db_password:
    file: ./secrets/db_password
  tls.crt:
    file: ./secrets/tls.crt
  tls.key:
    file: ./secrets/tls.key
