#!/usr/bin/env python3
"""The whole one-shot process, as a user waits for it: `hbaked bake HEIGHT --out DIR -q` from
process start to exit, REPEAT times; prints one JSON line: the median wall time, the median of
each stage the manifest reports (decode ... write), what lies outside them (process start-up:
loading the OpenCL runtime, opening the device; and exit), and the peak RSS.

Usage: bench/oneshot.py HBAKED HEIGHT SIZE REPEAT [hbaked bake flags...]"""
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time


def main(hbaked, height, size, repeat, flags):
    walls, stages = [], {}
    with tempfile.TemporaryDirectory() as out:
        for _ in range(repeat):
            t0 = time.perf_counter()
            subprocess.run([hbaked, "bake", height, "--out", out, "-q", *flags], check=True)
            walls.append(time.perf_counter() - t0)
            m = json.load(open(os.path.join(out, "manifest.json")))
            for s in m["stages"]:
                stages.setdefault(s["name"], []).append(s["seconds"])
            outputs = [o["map"] for o in m["outputs"]]
            written = sum(o["bytes"] for o in m["outputs"])
    med = {k: statistics.median(v) for k, v in stages.items()}
    wall = statistics.median(walls)
    print(json.dumps({
        "size": size, "repeat": repeat, "flags": " ".join(flags), "outputs": outputs,
        "wall_s": wall, "stage_s": med, "outside_s": wall - sum(med.values()),
        "bytes_written": written,
        # ru_maxrss of the children: the largest bake process (KiB).
        "peak_rss_mib": resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024}))


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), sys.argv[5:])
