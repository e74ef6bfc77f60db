#!/usr/bin/env bash
# Installs every Debian 12 package hbake needs to build, test and benchmark.
# Idempotent: skips apt entirely when everything is already installed.
set -euo pipefail

packages=(
  build-essential cmake pkg-config git curl clang libclang-rt-14-dev
  pocl-opencl-icd ocl-icd-opencl-dev opencl-clhpp-headers opencl-c-headers clinfo
  mesa-opencl-icd                   # rusticl: a second OpenCL implementation (RUSTICL_ENABLE=llvmpipe)
  oclgrind                          # every kernel under a simulator (tests/portability, label portability)
  libopenimageio-dev openimageio-tools
  libcpp-httplib-dev nlohmann-json3-dev libcli11-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  libsqlite3-dev libssl-dev openssl
  sqlite3                           # docs/deploy.md backup (.backup), tests/deploy/backup_restore.sh
  libpq-dev postgresql              # the shared job store (--store postgresql://), label cluster
  systemd python3-yaml yamllint shellcheck docker-compose  # deploy/validate.sh (label cluster)
  python3-numpy python3-matplotlib python3-venv wrk
  stress                            # scripts/soak-tests.sh: the suite beside a CPU load
  slowhttptest                      # bench/slow_clients.sh: slow bodies and slow readers
  python3-locust python3-requests   # bench/load (Locust 2.12, Debian)
  python3-pytest                    # client/python tests (ctest label studio)
  blender                           # the Blender add-on test (tests/blender, label studio; 3.4)
  chromium chromium-driver python3-selenium fonts-dejavu-core  # the web page's tests (label web)
)

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
if [ "${#missing[@]}" -eq 0 ]; then
  echo "install-deps: all ${#packages[@]} packages present"
else
  echo "install-deps: installing ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -q
  $SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
fi

# Python tools Debian does not package, from PyPI into their own venv ($HBAKE_TOOLS): schemathesis
# (the API fuzz test, tests/schemathesis.sh), pinned.
tools=${HBAKE_TOOLS:-/opt/hbake/tools}
schemathesis_version=4.32.5
# (grep reads all of pip's output: with -q it would stop early, and pip's SIGPIPE would fail the
# pipeline under pipefail, reinstalling every time.)
if "$tools/bin/pip" show schemathesis 2>/dev/null | grep -x "Version: $schemathesis_version" >/dev/null; then
  echo "install-deps: schemathesis $schemathesis_version present in $tools"
else
  echo "install-deps: installing schemathesis $schemathesis_version into $tools"
  $SUDO /usr/bin/python3 -m venv "$tools"
  $SUDO "$tools/bin/pip" install -q --disable-pip-version-check \
    "schemathesis==$schemathesis_version"
fi
