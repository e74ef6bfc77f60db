#!/bin/sh
# The image's entry point. Arguments that start with a flag are `hbaked serve`'s:
#   docker run hbake:pocl --role=worker --store=postgresql://hbake@db:5432/hbake ...
# A first argument that names another hbaked command runs that command:
#   docker compose run --rm api token create --store=postgresql://hbake@postgres:5432/hbake ...
# Either way, PGPASSWORD_FILE (a Compose or Docker secret) is read into libpq's PGPASSWORD
# first, so the database password is in neither the image, the command line nor
# `docker inspect`; the --store URL carries none.
set -eu
if [ -n "${PGPASSWORD_FILE:-}" ]; then
  if [ ! -r "$PGPASSWORD_FILE" ]; then
    echo "hbaked-entrypoint: PGPASSWORD_FILE $PGPASSWORD_FILE is not readable by uid $(id -u)" >&2
    exit 1
  fi
  PGPASSWORD=$(cat "$PGPASSWORD_FILE")
  export PGPASSWORD
  unset PGPASSWORD_FILE
fi
case "${1:-}" in
  serve | token | store | devices | bake | plan | render | --help | -h)
    exec /usr/local/bin/hbaked "$@" ;;
  *)
    exec /usr/local/bin/hbaked serve "$@" ;;
esac
