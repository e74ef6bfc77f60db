#!/usr/bin/env python3
"""Batch throughput: 100 small height maps through the daemon, three ways, in one run.

1. `hbake submit DIR --jobs N --out OUT` (the C++ client's batch), against a fresh daemon;
   then the same command again (the resume path: every map already in OUT, nothing asked of the
   server but nothing either — the record's SHA-256s are checked locally).
2. `hbake.Client.submit_many(..., jobs=N)` (the Python client), against another fresh daemon.
3. The farm-script baseline: `hbaked bake MAP --out DIR` once per map, one after another (a
   process per map, as a shell or Blender loop would run it).

Every daemon gets its own data dir (the idempotency keys of one run must not find the other's
jobs) and the same warm kernel cache. Writes docs/batch.md.

Usage: bench/batch.py BUILD_DIR OUT_MD [--maps 100] [--size 128] [--jobs 4] [--repeat 3]
"""
import argparse
import math
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "client" / "python"))
sys.path.insert(0, str(REPO / "client" / "python" / "tests"))
import hbake  # noqa: E402
from conftest import png16  # noqa: E402
from daemon import Daemon  # noqa: E402

SPEC = {"outputs": ["shadowed_normal", "ao", "normal"], "depth": 0.05, "quality": "production"}


def make_maps(folder: Path, count: int, size: int) -> None:
    folder.mkdir(parents=True)
    for i in range(count):
        fx, fy, phase = 1 + i % 4, 1 + (i // 4) % 3, i * 0.37
        (folder / f"mat_{i:03d}.png").write_bytes(png16(size, size, lambda x, y: 0.5 + 0.22 * (
            math.sin(2 * math.pi * fx * x / size + phase) + math.cos(2 * math.pi * fy * y / size))))


def timed(fn):
    t0 = time.monotonic()
    result = fn()
    return time.monotonic() - t0, result


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("build_dir")
    ap.add_argument("out_md")
    ap.add_argument("--maps", type=int, default=100)
    ap.add_argument("--size", type=int, default=128)
    ap.add_argument("--jobs", type=int, default=4)
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    build = Path(a.build_dir).resolve()
    hbaked, client_bin = build / "server" / "hbaked", build / "client" / "hbake"
    os.environ["HBAKED"] = str(hbaked)  # the daemon the Daemon helper starts
    work = Path(tempfile.mkdtemp(prefix="hbake-batch-"))
    spec_file = work / "spec.json"
    import json
    spec_file.write_text(json.dumps(SPEC))
    maps = work / "maps"
    make_maps(maps, a.maps, a.size)
    # Warm-up (untimed): the kernels of this output set into the cache every way then reads.
    subprocess.run([str(hbaked), "bake", str(sorted(maps.glob("*.png"))[0]), "--spec",
                    str(spec_file), "--out", str(work / "warmup")], check=True, capture_output=True)
    load0 = os.getloadavg()
    rows = {"cli": [], "cli_resume": [], "python": [], "oneshot": []}
    try:
        for r in range(a.repeat):
            # 1. the C++ client's batch, then its resume.
            d = Daemon(work / f"cli{r}")
            d.data_dir.mkdir()
            d.start()
            out = work / f"cli_out{r}"
            cmd = [str(client_bin), "--server", d.url, "submit", str(maps), "--spec", str(spec_file),
                   "--out", str(out), "--jobs", str(a.jobs), "--json"]
            t, run = timed(lambda: subprocess.run(cmd, capture_output=True, text=True))
            items = json.loads(run.stdout)
            assert run.returncode == 0 and all(i["state"] == "succeeded" for i in items), run.stderr
            rows["cli"].append(t)
            t, run = timed(lambda: subprocess.run(cmd, capture_output=True, text=True))
            assert all(i["cached"] for i in json.loads(run.stdout))
            rows["cli_resume"].append(t)
            d.stop()
            # 2. the Python client.
            d = Daemon(work / f"py{r}")
            d.data_dir.mkdir()
            d.start()
            client = hbake.Client(d.url)
            t, items = timed(lambda: client.submit_many(sorted(maps.glob("*.png")), SPEC,
                                                        work / f"py_out{r}", jobs=a.jobs))
            assert all(i.state == "succeeded" for i in items), [i.error for i in items]
            rows["python"].append(t)
            d.stop()
            # 3. a process per map.
            def oneshot():
                for m in sorted(maps.glob("*.png")):
                    subprocess.run([str(hbaked), "bake", str(m), "--spec", str(spec_file), "--out",
                                    str(work / f"one{r}" / m.stem)], check=True,
                                   capture_output=True)
            t, _ = timed(oneshot)
            rows["oneshot"].append(t)
            print(f"batch: round {r + 1}: " + ", ".join(f"{k} {v[-1]:.1f} s" for k, v in rows.items()),
                  file=sys.stderr)
    finally:
        load1 = os.getloadavg()
        shutil.rmtree(work, ignore_errors=True)

    med = {k: statistics.median(v) for k, v in rows.items()}
    n = a.maps
    cpu = subprocess.run(["sh", "-c", "grep -m1 'model name' /proc/cpuinfo | cut -d: -f2"],
                         capture_output=True, text=True).stdout.strip()
    L = ["# Batch throughput: 100 small maps through the daemon\n",
         "Generated by `bench/batch.sh` (`bench/batch.py`); do not edit by hand.\n",
         "## Setup\n",
         f"- **Machine**: {os.cpu_count()} CPU cores ({cpu}), PoCL on the CPU, "
         f"POCL_MAX_PTHREAD_COUNT={os.environ.get('POCL_MAX_PTHREAD_COUNT', '?')}; load average "
         f"(1, 5, 15 min) {' '.join(f'{x:.2f}' for x in load0)} at the start, "
         f"{' '.join(f'{x:.2f}' for x in load1)} at the end. A shared machine: medians of "
         f"{a.repeat} rounds, each round running the three ways one after the other.",
         f"- **Maps**: {n} tileable {a.size}² 16-bit PNGs (sums of sines, each different); spec "
         f"`{json.dumps(SPEC)}`.",
         f"- **Ways**: the C++ client's batch `hbake submit DIR --spec FILE --out OUT --jobs "
         f"{a.jobs}` and the Python client's `submit_many(..., jobs={a.jobs})`, each against a "
         "fresh daemon (`hbaked serve`, its own data dir, the kernel cache warmed by one untimed bake of the spec before the rounds) and timed from "
         "the command's start to its last map on disk (submit, wait over the event stream, fetch "
         "with SHA-256 checks); the resume run is the same command again with every map already "
         "in OUT; the baseline runs `hbaked bake MAP --spec FILE --out DIR` once per map, one "
         "after another (a process per map, as a farm script would).",
         "",
         "## Results\n",
         "| way | seconds (median) | maps/s | per map | rounds |",
         "|---|---|---|---|---|"]
    label = {"cli": f"`hbake submit DIR --jobs {a.jobs}`",
             "cli_resume": "the same again (resume: everything already there)",
             "python": f"Python `submit_many(jobs={a.jobs})`",
             "oneshot": "`hbaked bake` per map (baseline)"}
    for k in ("cli", "cli_resume", "python", "oneshot"):
        L.append(f"| {label[k]} | {med[k]:.2f} | {n / med[k]:.1f} | {1000 * med[k] / n:.0f} ms | "
                 + ", ".join(f"{x:.2f}" for x in rows[k]) + " |")
    L.append("")
    L.append(f"Through the daemon a batch of {n} maps takes {med['cli']:.1f} s with the C++ client "
             f"and {med['python']:.1f} s with the Python client, against {med['oneshot']:.1f} s for a "
             f"process per map: **{med['oneshot'] / med['cli']:.1f}×** and "
             f"**{med['oneshot'] / med['python']:.1f}×** faster (the daemon keeps the device and "
             "its kernels up; a process per map opens the device and loads its kernels each "
             f"time). Resuming a finished batch costs {med['cli_resume']:.2f} s (hashing the "
             "inputs and the maps on disk).\n")
    Path(a.out_md).write_text("\n".join(L))
    print(f"wrote {a.out_md}", file=sys.stderr)


if __name__ == "__main__":
    main()
