#!/usr/bin/env python3
"""Leak benchmark: run a daemon, push many tiny jobs through it, sample its RSS.

    /usr/bin/python3 bench/load/leak.py --out build/load-results [--jobs 20000]
        [--checkpoints 2000,20000] [--parallel 4] [--size 16] [--time-limit 1500]

Each job is a 16² map with the cheapest spec there is (`{"outputs": ["normal"]}`: no horizon
pass). P clients submit and poll one job each at a time. The daemon's VmRSS (/proc/PID/status)
is sampled every `--sample-every` finished jobs and at each checkpoint; the samples are written
to OUT/leak_samples.csv as they come, so an interrupted run (Ctrl-C, --time-limit) still reports
what it reached. Writes OUT/leak.json: RSS at each checkpoint, the ratio last/first, and the
slope in bytes per job (least squares over the samples from the first checkpoint on).
A benchmark, not a test: it reports what it measures and exits 0 unless jobs failed.
"""
from __future__ import annotations

import argparse
import json
import shutil
import signal
import sys
import threading
import time
from pathlib import Path

import numpy as np
import requests

sys.path.insert(0, str(Path(__file__).resolve().parent))
import hbload  # noqa: E402

SPEC = {"outputs": ["normal"]}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--hbaked", type=Path, default=hbload.DEFAULT_HBAKED)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--jobs", type=int, default=20000)
    ap.add_argument("--checkpoints", default=None,
                    help="comma list of job counts (default: jobs/10,jobs, i.e. 2000,20000)")
    ap.add_argument("--parallel", type=int, default=4)
    ap.add_argument("--size", type=int, default=16)
    ap.add_argument("--sample-every", type=int, default=100)
    ap.add_argument("--time-limit", type=float, default=1500, help="seconds; stops early")
    a = ap.parse_args()
    checkpoints = sorted({int(x) for x in a.checkpoints.split(",")} if a.checkpoints
                         else {max(1, a.jobs // 10), a.jobs})
    a.out.mkdir(parents=True, exist_ok=True)
    data_dir = a.out / "leak-data"
    shutil.rmtree(data_dir, ignore_errors=True)
    height = hbload.png16_gray(hbload.height_map(a.size, 99))
    d = hbload.Daemon(a.hbaked, data_dir, a.out / "leak-daemon.log",
                      ["--max-queue", str(max(1000, 4 * a.parallel))])
    d.log_path.unlink(missing_ok=True)

    lock = threading.Lock()
    state = {"next": 0, "done": 0, "failed": 0, "errors": {}}
    stop = threading.Event()
    samples = []  # (seconds, jobs done, rss kB)
    csv = open(a.out / "leak_samples.csv", "w")
    csv.write("seconds,jobs_done,rss_kb\n")
    at_checkpoint = {}

    def sample(done):
        kb = d.rss_kb()
        if kb is None:
            return
        t = time.monotonic() - t0
        samples.append((t, done, kb))
        csv.write(f"{t:.2f},{done},{kb}\n")
        csv.flush()
        if done in checkpoints:
            at_checkpoint[done] = kb

    def worker():
        s = requests.Session()
        while not stop.is_set():
            with lock:
                if state["next"] >= a.jobs:
                    return
                state["next"] += 1
            try:
                r = s.post(d.url + "/v1/jobs",
                           files=hbload.multipart(SPEC, "tiny.png", height), timeout=30)
                if r.status_code != 202:
                    raise RuntimeError(f"POST {r.status_code} {r.text[:100]}")
                job_id = r.json()["id"]
                wait = 0.002
                while True:
                    j = s.get(f"{d.url}/v1/jobs/{job_id}", timeout=30).json()
                    if j["state"] in hbload.FINAL_STATES:
                        break
                    time.sleep(wait)
                    wait = min(wait * 2, 0.05)
                ok = j["state"] == "succeeded"
                why = None if ok else f"state {j['state']}"
            except Exception as e:  # counted, and the run goes on
                ok, why = False, f"{type(e).__name__}: {str(e)[:80]}"
            with lock:
                if ok:
                    state["done"] += 1
                    n = state["done"]
                    if n % a.sample_every == 0 or n in checkpoints:
                        sample(n)
                else:
                    state["failed"] += 1
                    state["errors"][why] = state["errors"].get(why, 0) + 1

    interrupted = []
    signal.signal(signal.SIGINT, lambda *_: (interrupted.append(1), stop.set()))
    try:
        d.start()
        t0 = time.monotonic()
        sample(0)
        threads = [threading.Thread(target=worker, daemon=True) for _ in range(a.parallel)]
        for t in threads:
            t.start()
        last_print = 0.0
        while any(t.is_alive() for t in threads):
            time.sleep(0.5)
            el = time.monotonic() - t0
            if el > a.time_limit:
                stop.set()
            if el - last_print >= 30:
                last_print = el
                print(f"leak: {state['done']} jobs in {el:.0f} s, RSS {d.rss_kb()} kB",
                      flush=True)
        for t in threads:
            t.join()
        seconds = time.monotonic() - t0
        with lock:
            sample(state["done"]) if not samples or samples[-1][1] != state["done"] else None
    finally:
        rc = d.stop()
        csv.close()

    done = state["done"]
    reached = [c for c in checkpoints if c <= done]
    res = {
        "jobs_requested": a.jobs, "jobs_done": done, "jobs_failed": state["failed"],
        "errors": state["errors"], "parallel": a.parallel, "size": a.size, "spec": SPEC,
        "seconds": seconds, "jobs_per_s": done / seconds if seconds else None,
        "checkpoints": checkpoints,
        "rss_kb_at": {str(c): at_checkpoint.get(c) for c in reached},
        "rss_kb_start": samples[0][2] if samples else None,
        "rss_kb_end": samples[-1][2] if samples else None,
        "interrupted": bool(interrupted) or done < a.jobs, "final_stop_rc": rc,
        "samples": len(samples),
    }
    if len(reached) >= 2 and at_checkpoint.get(reached[0]) and at_checkpoint.get(reached[-1]):
        res["ratio"] = at_checkpoint[reached[-1]] / at_checkpoint[reached[0]]
    tail = [(n, kb) for _, n, kb in samples if n >= reached[0]] if reached else []
    if len(tail) >= 3:
        x = np.array([n for n, _ in tail], float)
        y = np.array([kb for _, kb in tail], float) * 1024
        res["slope_bytes_per_job"] = float(np.polyfit(x, y, 1)[0])
    (a.out / "leak.json").write_text(json.dumps(res, indent=1))
    print("leak: " + json.dumps({k: res.get(k) for k in (
        "jobs_done", "jobs_failed", "jobs_per_s", "rss_kb_at", "ratio",
        "slope_bytes_per_job")}), flush=True)
    return 0 if state["failed"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
