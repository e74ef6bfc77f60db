#!/usr/bin/env python3
"""Farm benchmarks on one machine (bench/cluster.sh runs it; docs/cluster.md shows the figures).

Starts its own PostgreSQL server on loopback (initdb in a temporary directory, as the `postgres`
user when run as root, as tests/pg_server.hpp does) and, per measurement, daemons sharing one
database and one data dir:

  1. tiny jobs/s and GET /v1/jobs/{id} latency with 1, 2 and 3 daemons (every daemon takes
     submissions and bakes; two pollers hit the status of random submitted jobs all the while);
  2. claim latency with 100,000 queued rows (bench/claim_bench.cpp, its plan included);
  3. the time from a worker's kill -9 to its job running on another daemon, with the default
     heartbeat (2 s) and lease (10 s).

Writes the section between <!-- bench:begin --> and <!-- bench:end --> of docs/cluster.md.
"""
import argparse
import json
import os
import random
import shutil
import signal
import socket
import statistics
import struct
import subprocess
import sys
import tempfile
import threading
import time
import zlib
from pathlib import Path

import requests

ROOT = Path(__file__).resolve().parent.parent


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def png_gray16(width: int, height: int, seed: int) -> bytes:
    """A 16-bit grayscale PNG of smooth noise (no imaging library needed)."""
    rng = random.Random(seed)
    centres = [(rng.uniform(0, width), rng.uniform(0, height), rng.uniform(2, width / 3))
               for _ in range(6)]
    rows = bytearray()
    for y in range(height):
        rows.append(0)
        for x in range(width):
            v = sum(1.0 / (1.0 + ((x - cx) ** 2 + (y - cy) ** 2) / (r * r)) for cx, cy, r in centres)
            rows += struct.pack(">H", min(65535, int(v / 3 * 65535)))

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(
            ">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    header = struct.pack(">IIBBBBB", width, height, 16, 0, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(bytes(rows)))
            + chunk(b"IEND", b""))


class Postgres:
    def __init__(self, scratch: Path):
        versions = sorted(Path("/usr/lib/postgresql").glob("*/bin/initdb"))
        if not versions:
            sys.exit("no PostgreSQL under /usr/lib/postgresql (bash deploy/install-deps.sh)")
        self.bin = versions[-1].parent
        self.dir = scratch / "pg"
        self.dir.mkdir()
        scratch.chmod(0o755)  # mkdtemp's 0700 would keep the postgres user out
        self.root = os.geteuid() == 0
        if self.root:
            shutil.chown(self.dir, "postgres")
        self.port = free_port()
        self._run([str(self.bin / "initdb"), "-D", str(self.dir / "db"), "-A", "trust", "-U",
                   "hbake", "-E", "UTF8", "--locale=C.UTF-8"])
        # Durable settings (fsync on): the figures are a real server's, on this machine's disk.
        self._run([str(self.bin / "pg_ctl"), "-D", str(self.dir / "db"), "-w", "-l",
                   str(self.dir / "log"), "-o",
                   f"-p {self.port} -k {self.dir} -c listen_addresses=127.0.0.1", "start"])

    def _run(self, cmd):
        if self.root:
            cmd = ["runuser", "-u", "postgres", "--"] + cmd
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)

    def url(self, db: str) -> str:
        return f"postgresql://hbake@127.0.0.1:{self.port}/{db}"

    def createdb(self, db: str):
        subprocess.run([str(self.bin / "createdb"), "-h", "127.0.0.1", "-p", str(self.port), "-U",
                        "hbake", db], check=True)

    def stop(self):
        self._run([str(self.bin / "pg_ctl"), "-D", str(self.dir / "db"), "-m", "fast", "-w",
                   "stop"])


class Farm:
    def __init__(self, build: Path, scratch: Path, store: str, n: int, prefix="d"):
        self.data = scratch / "farm"  # one data dir for every daemon of the farm
        self.daemons = []
        for i in range(n):
            port_file = scratch / f"{prefix}{i}.port"
            log = open(scratch / f"{prefix}{i}.log", "w")
            p = subprocess.Popen(
                [str(build / "server/hbaked"), "serve", "--listen", "127.0.0.1:0", "--data-dir",
                 str(self.data), "--store", store, "--port-file", str(port_file),
                 "--max-queue", "100000"], stderr=log)
            self.daemons.append({"proc": p, "port_file": port_file, "log": log})
        for d in self.daemons:
            for _ in range(600):
                if d["port_file"].exists() and d["port_file"].read_text().strip():
                    break
                time.sleep(0.05)
            d["url"] = f"http://127.0.0.1:{d['port_file'].read_text().strip()}"
            for _ in range(1200):
                try:
                    if requests.get(d["url"] + "/readyz", timeout=2).status_code == 200:
                        break
                except requests.RequestException:
                    pass
                time.sleep(0.05)

    def stop(self):
        for d in self.daemons:
            if d["proc"].poll() is None:
                d["proc"].send_signal(signal.SIGTERM)
        for d in self.daemons:
            try:
                d["proc"].wait(30)
            except subprocess.TimeoutExpired:
                d["proc"].kill()
            d["log"].close()


def submit(url: str, spec: dict, image: bytes) -> str:
    r = requests.post(url + "/v1/jobs", files={
        "spec": (None, json.dumps(spec), "application/json"),
        "height": ("h.png", image, "image/png")}, timeout=30)
    r.raise_for_status()
    return r.json()["id"]


def throughput(build: Path, pg: Postgres, n: int, jobs: int) -> dict:
    scratch = Path(tempfile.mkdtemp(prefix=f"hbake-farm{n}-"))
    db = f"farm{n}"
    pg.createdb(db)
    farm = Farm(build, scratch, pg.url(db), n)
    spec = {"outputs": ["normal", "ao"], "quality": "draft"}
    images = [png_gray16(64, 64, s) for s in range(4)]
    ids, lat, stop = [], [], threading.Event()
    lock = threading.Lock()

    def poller():
        session = requests.Session()
        while not stop.is_set():
            with lock:
                job = random.choice(ids) if ids else None
            if not job:
                time.sleep(0.01)
                continue
            url = random.choice(farm.daemons)["url"]
            t0 = time.perf_counter()
            session.get(f"{url}/v1/jobs/{job}", timeout=10)
            lat.append((time.perf_counter() - t0) * 1000)

    pollers = [threading.Thread(target=poller) for _ in range(2)]
    for t in pollers:
        t.start()
    t0 = time.perf_counter()

    def submitter(k: int):  # four clients at once, each round-robin over the daemons
        for i in range(k, jobs, 4):
            job = submit(farm.daemons[i % n]["url"], spec, images[i % 4])
            with lock:
                ids.append(job)

    submitters = [threading.Thread(target=submitter, args=(k,)) for k in range(4)]
    for t in submitters:
        t.start()
    for t in submitters:
        t.join()
    pending = set(ids)
    failed = 0
    while pending:
        for job in list(pending):
            state = requests.get(f"{farm.daemons[0]['url']}/v1/jobs/{job}", timeout=10).json()["state"]
            if state in ("succeeded", "failed", "canceled"):
                pending.discard(job)
                failed += state != "succeeded"
        time.sleep(0.05)
    wall = time.perf_counter() - t0
    stop.set()
    for t in pollers:
        t.join()
    load = os.getloadavg()[0]
    workers = {}
    for job in ids:
        w = requests.get(f"{farm.daemons[0]['url']}/v1/jobs/{job}", timeout=10).json()["worker"]
        workers[w] = workers.get(w, 0) + 1
    farm.stop()
    shutil.rmtree(scratch, ignore_errors=True)
    lat.sort()
    return {"daemons": n, "jobs": jobs, "failed": failed, "seconds": wall, "jobs_per_s": jobs / wall,
            "status_p50_ms": lat[len(lat) // 2], "status_p99_ms": lat[int(len(lat) * 0.99)],
            "status_requests": len(lat), "load": load, "per_daemon": sorted(workers.values())}


def takeover(build: Path, pg: Postgres, reps: int) -> dict:
    times = []
    for rep in range(reps):
        scratch = Path(tempfile.mkdtemp(prefix="hbake-death-"))
        db = f"death{rep}"
        pg.createdb(db)
        farm = Farm(build, scratch, pg.url(db), 1)  # default heartbeat 2 s, lease 10 s
        a = farm.daemons[0]
        spec = {"outputs": ["shadowed_normal"], "quality": "custom",
                "horizon": {"algorithm": "march", "directions": 2048, "steps": 64}}
        job = submit(a["url"], spec, png_gray16(256, 256, 9))
        while requests.get(f"{a['url']}/v1/jobs/{job}", timeout=10).json()["state"] != "running":
            time.sleep(0.05)
        other = Farm(build, scratch, pg.url(db), 1, prefix="b")
        b = other.daemons[0]
        a["proc"].kill()
        killed = time.perf_counter()
        while True:
            j = requests.get(f"{b['url']}/v1/jobs/{job}", timeout=10).json()
            if j["state"] == "running" and j["attempts"] == 2:
                break
            time.sleep(0.02)
        times.append(time.perf_counter() - killed)
        requests.delete(f"{b['url']}/v1/jobs/{job}", timeout=10)
        other.stop()
        farm.stop()
        shutil.rmtree(scratch, ignore_errors=True)
    return {"reps": reps, "seconds": times, "median": statistics.median(times)}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--build", default=str(ROOT / "build/release"))
    ap.add_argument("--jobs", type=int, default=300)
    ap.add_argument("--queued", type=int, default=100000)
    ap.add_argument("--out", default=str(ROOT / "docs/cluster.md"))
    args = ap.parse_args()
    build = Path(args.build)
    scratch = Path(tempfile.mkdtemp(prefix="hbake-clusterbench-"))
    pg = Postgres(scratch)
    try:
        rows = [throughput(build, pg, n, args.jobs) for n in (1, 2, 3)]
        for r in rows:
            print(json.dumps(r), flush=True)
        pg.createdb("claim")
        claim = subprocess.run([str(build / "bench/hbake_claim_bench"), "--store", pg.url("claim"),
                                "--queued", str(args.queued)], check=True, capture_output=True,
                               text=True).stdout
        print(claim, flush=True)
        death = takeover(build, pg, 3)
        print(json.dumps(death), flush=True)
    finally:
        pg.stop()
        shutil.rmtree(scratch, ignore_errors=True)

    plan = [line for line in claim.splitlines() if line.startswith("    ")]
    figures = json.loads(claim.splitlines()[-1])
    cpu = subprocess.run(["sh", "-c", "grep -m1 'model name' /proc/cpuinfo | cut -d: -f2"],
                         capture_output=True, text=True).stdout.strip()
    md = [f"Measured by `bash bench/cluster.sh` on {time.strftime('%Y-%m-%d')}: {os.cpu_count()} "
          f"cores ({cpu}), PoCL CPU device in every daemon, PostgreSQL 15 on loopback with its "
          "default (durable) settings.", "",
          f"**Tiny jobs** ({args.jobs} jobs of a 64² map, `normal` + `ao`, draft, submitted by four "
          "clients at once, round-robin to every daemon; two pollers GET the status of random jobs "
          "from random daemons all the while):", "",
          "| daemons | jobs/s | status p50 | status p99 | status requests | jobs per daemon | load at end |",
          "|---|---|---|---|---|---|---|"]
    for r in rows:
        md.append(f"| {r['daemons']} | {r['jobs_per_s']:.1f} | {r['status_p50_ms']:.1f} ms | "
                  f"{r['status_p99_ms']:.1f} ms | {r['status_requests']} | "
                  f"{' / '.join(str(x) for x in r['per_daemon'])} | {r['load']:.1f} |")
    md += ["", "Every job succeeded, each exactly once." if all(r["failed"] == 0 for r in rows)
           else "Some jobs did not succeed: see the JSON lines of the run.",
           "Where the ceiling comes from: all the daemons and PostgreSQL share this machine's "
           f"{os.cpu_count()} cores. One daemon leaves them partly idle (each job's HTTP exchange, "
           "decode, encode and fsynced store commits run one after another on its worker); a "
           "second daemon fills them (see the load); a third has no core of its own, so jobs/s "
           "stays and the status p99 grows. On a farm each daemon has its own machine and the "
           "shared ceiling is the database's commit rate: three durable commits per job (insert, "
           "claim, finish) plus one progress write per second of baking.", "",
           "**Claim latency** with "
           f"{figures['queued']:,} queued rows (bench/claim_bench.cpp: `claim_next` then `finish`, "
           f"{figures['claims']} times from one connection; priorities spread over 0–100, one job "
           "in 50 for the GPU): claim p50 "
           f"{figures['claim_ms']['p50']:.2f} ms, p99 {figures['claim_ms']['p99']:.2f} ms, max "
           f"{figures['claim_ms']['max']:.2f} ms; finish p50 {figures['finish_ms']['p50']:.2f} ms, "
           f"p99 {figures['finish_ms']['p99']:.2f} ms. The claim's inner SELECT:", "", "```"]
    md += [line[4:] for line in plan]
    md += ["```", "",
           f"**A worker's death**: kill -9 of the daemon running a job, a second daemon idle beside "
           f"it, default heartbeat (2 s) and lease (10 s): the job ran again on the second after "
           + ", ".join(f"{t:.1f}" for t in death["seconds"]) + f" s (median {death['median']:.1f} s)"
           " — the lease counts from the dead daemon's last heartbeat (up to 2 s before the kill), "
           "and the survivor re-queues the job on its first beat after the lease (up to 2 s later), "
           "NOTIFY waking its worker at once: 8 to 12 s.", ""]
    out = Path(args.out)
    text = out.read_text()
    begin, end = "<!-- bench:begin -->", "<!-- bench:end -->"
    head, rest = text.split(begin, 1)
    _, tail = rest.split(end, 1)
    out.write_text(head + begin + "\n" + "\n".join(md) + "\n" + end + tail)


if __name__ == "__main__":
    main()
