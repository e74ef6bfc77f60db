#!/usr/bin/env bash
# Screenshots of the web page into docs/ (web-dashboard.png, web-job.png, web-viewer.png,
# web-compare.png) and the viewer's frame rate in headless Chromium (SwiftShader: the CPU, not a
# GPU) for 256 x 256 and 2048 x 2048 maps, written to docs/web.md between the bench markers.
# Usage: bash bench/web.sh [build dir, default build/release]
set -euo pipefail
cd "$(dirname "$0")/.."
build="${1:-build/release}"
export OCL_ICD_FILENAMES="${OCL_ICD_FILENAMES:-libpocl.so.2}" POCL_MAX_PTHREAD_COUNT="$(nproc)"
export HBAKED="$build/server/hbaked" HBAKE_EXAMPLES="$PWD/examples"
figures="$(/usr/bin/python3 tests/web/screenshots.py docs | tail -1)"
echo "$figures"
/usr/bin/python3 - "$figures" <<'PY'
import json, re, sys, time, os
f = json.loads(sys.argv[1])
load = os.getloadavg()[0]
table = "\n".join([
    f"Measured {time.strftime('%Y-%m-%d')} by `bash bench/web.sh` (load {load:.1f}, {os.cpu_count()} cores), "
    f"renderer: {f['renderer']}.",
    "",
    "| maps | shape | frames/s (all five panes redrawn each frame) |",
    "|---|---|---|",
    f"| 256 x 256 | torus | {f['fps_256_torus']} |",
    f"| 2048 x 2048 | plane | {f['fps_2048_plane']} |",
    f"| 2048 x 2048 | torus | {f['fps_2048_torus']} |",
    "",
    f"Opening the viewer on a 2048 x 2048 job (five maps and the height: the server converts each "
    f"EXR to a 16-bit PNG once and keeps it, the page inflates and uploads them): "
    f"{f['load_2048_first_s']} s the first time, {f['load_2048_again_s']} s again.",
])
path = "docs/web.md"
text = open(path).read()
text, n = re.subn(r"(<!-- bench:begin -->\n).*?(<!-- bench:end -->)", lambda m: m.group(1) + table + "\n" + m.group(2), text, flags=re.S)
assert n == 1, "docs/web.md has no bench markers"
open(path, "w").write(text)
PY
