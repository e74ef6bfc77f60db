#!/usr/bin/env python3
"""Chaos test: queue N varied jobs, kill -9 the daemon K times at seeded random moments while
they run (restarting it on the same data dir each time), then check that every job succeeded and
that each output is its listed SHA-256, names its job (hbake:job) and is otherwise byte-identical
to a one-shot bake of the same input and spec (hbload.map_digest: the file but for hbake:job).

    /usr/bin/python3 bench/load/chaos.py --out build/load-results [--jobs 100] [--kills 20]
        [--seed 7] [--min-delay 0.5] [--max-delay 7.5] [--time-limit 1500]

Loopback only: it starts its own daemon (`hbaked serve --listen 127.0.0.1:0`) on a fresh data
dir and kills it on exit. Writes OUT/chaos.json; exit code 0 only when N/N jobs are identical.
"""
from __future__ import annotations

import argparse
import json
import random
import shutil
import sys
import time
from collections import Counter
from pathlib import Path

import requests

sys.path.insert(0, str(Path(__file__).resolve().parent))
import hbload  # noqa: E402

# Small and varied, and enough work (about two minutes on 2 cores) that the kills land while
# jobs run: 128² to 1024², every spec in the catalogue, all priorities.
CHAOS_SIZES = (128, 256, 512, 512, 1024)
CHAOS_SEEDS = (11, 12, 13)


def plan(n: int, rng: random.Random):
    jobs = []
    for i in range(n):
        size = rng.choice(CHAOS_SIZES)
        seed = rng.choice(CHAOS_SEEDS)
        spec_name = rng.choice(sorted(hbload.SPECS))
        spec = hbload.with_priority(spec_name, rng.choice(hbload.PRIORITIES))
        jobs.append({"i": i, "size": size, "seed": seed, "spec_name": spec_name, "spec": spec})
    return jobs


def states(url: str) -> Counter:
    c = Counter()
    token = None
    while True:
        q = f"{url}/v1/jobs?limit=500" + (f"&page_token={token}" if token else "")
        r = requests.get(q, timeout=10)
        r.raise_for_status()
        doc = r.json()
        c.update(j["state"] for j in doc["jobs"])
        token = doc.get("next_page_token")
        if not token:
            return c


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--hbaked", type=Path, default=hbload.DEFAULT_HBAKED)
    ap.add_argument("--out", type=Path, required=True, help="results folder (chaos.json, logs)")
    ap.add_argument("--cache", type=Path, default=hbload.REPO / "build" / "load-cache")
    ap.add_argument("--jobs", type=int, default=100)
    ap.add_argument("--kills", type=int, default=20)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--min-delay", type=float, default=0.5,
                    help="seconds after the daemon is ready before the next kill, at least")
    ap.add_argument("--max-delay", type=float, default=7.5, help="... and at most")
    ap.add_argument("--time-limit", type=float, default=1500, help="whole run, seconds")
    a = ap.parse_args()
    t_begin = time.monotonic()
    deadline = t_begin + a.time_limit
    rng = random.Random(a.seed)
    a.out.mkdir(parents=True, exist_ok=True)
    data_dir = a.out / "chaos-data"
    shutil.rmtree(data_dir, ignore_errors=True)
    log_path = a.out / "chaos-daemon.log"
    log_path.unlink(missing_ok=True)

    jobs = plan(a.jobs, rng)
    cat = hbload.Catalogue(a.cache, a.hbaked)
    t0 = time.monotonic()
    for j in jobs:
        j["input"], data = cat.input(j["size"], j["seed"])
        j["expected"] = cat.expected(j["input"], data, j["spec"]).files
    oneshot_s = time.monotonic() - t0
    print(f"chaos: expected hashes for {a.jobs} jobs ready ({oneshot_s:.1f} s)", flush=True)

    d = hbload.Daemon(a.hbaked, data_dir, log_path)
    result = {"jobs": a.jobs, "kills_planned": a.kills, "seed": a.seed,
              "delay_range_s": [a.min_delay, a.max_delay], "kills": [], "restart_failures": []}
    try:
        result["first_start_s"] = d.start()
        s = requests.Session()
        ids = []
        for j in jobs:
            _, data = cat.input(j["size"], j["seed"])
            r = s.post(d.url + "/v1/jobs", files=hbload.multipart(j["spec"], j["input"], data),
                       headers={"Idempotency-Key": f"chaos-{a.seed}-{j['i']}"}, timeout=60)
            if r.status_code not in (200, 202):
                raise RuntimeError(f"submit {j['i']}: {r.status_code} {r.text[:300]}")
            j["id"] = r.json()["id"]
            ids.append(j["id"])
        print(f"chaos: {a.jobs} jobs queued", flush=True)

        for k in range(a.kills):
            if time.monotonic() > deadline:
                break
            delay = rng.uniform(a.min_delay, a.max_delay)
            time.sleep(delay)
            try:
                before = dict(states(d.url))
                running = [x["job"] for x in
                           requests.get(d.url + "/v1/devices", timeout=10).json()["devices"]
                           if x.get("job")]
            except requests.RequestException as e:
                before, running = {"error": str(e)}, []
            d.kill9()
            entry = {"kill": k + 1, "delay_s": round(delay, 3), "states_before": before,
                     "running": running}
            for attempt in range(3):
                try:
                    entry["restart_s"] = round(d.start(), 3)
                    break
                except RuntimeError as e:
                    result["restart_failures"].append({"kill": k + 1, "attempt": attempt,
                                                       "error": str(e)})
                    d.kill9()
            else:
                raise RuntimeError(f"daemon does not restart after kill {k + 1}")
            result["kills"].append(entry)
            print(f"chaos: kill {k + 1}/{a.kills} after {delay:.2f} s; before: {before}; "
                  f"back in {entry['restart_s']:.2f} s", flush=True)

        # Every job to a final state, then check every output.
        while time.monotonic() < deadline:
            c = states(d.url)
            if sum(c[x] for x in hbload.FINAL_STATES) >= a.jobs:
                break
            time.sleep(0.5)
        result["drain_states"] = dict(states(d.url))
        identical, problems, attempts = 0, [], Counter()
        for j in jobs:
            r = s.get(f"{d.url}/v1/jobs/{j['id']}", timeout=30)
            if r.status_code != 200:
                problems.append({"i": j["i"], "id": j["id"], "why": f"GET {r.status_code}"})
                continue
            job = r.json()
            attempts[job.get("attempts")] += 1
            if job["state"] != "succeeded":
                problems.append({"i": j["i"], "id": j["id"], "state": job["state"],
                                 "error": job.get("error")})
                continue
            listed = {o["file"]: o for o in job["outputs"]}
            bad = []
            if set(listed) != set(j["expected"]):
                bad.append(f"files {sorted(listed)} != one-shot {sorted(j['expected'])}")
            for f, o in listed.items():
                body = s.get(d.url + o["url"], timeout=120)
                if body.status_code != 200:
                    bad.append(f"{f}: GET {body.status_code}")
                    continue
                h = hbload.sha256_hex(body.content)
                if h != o["sha256"]:
                    bad.append(f"{f}: body {h} != listed {o['sha256']}")
                bad += hbload.served_map_problems(f, body.content, j["id"], j["expected"])
            if bad:
                problems.append({"i": j["i"], "id": j["id"], "spec": j["spec"],
                                 "input": j["input"], "problems": bad})
            else:
                identical += 1
        listed_total = sum(states(d.url).values())
        result.update({
            "identical": identical, "problems": problems,
            "attempts_histogram": {str(k): v for k, v in sorted(attempts.items(), key=str)},
            "jobs_listed": listed_total,
            "kills_done": len(result["kills"]),
            "kills_with_work_pending": sum(
                1 for e in result["kills"]
                if e["states_before"].get("queued", 0) + e["states_before"].get("running", 0)),
            "distinct_jobs_hit": len({j for e in result["kills"] for j in e["running"]}),
            "daemon_starts": d.starts,
            "oneshot_s": oneshot_s,
            "seconds": time.monotonic() - t_begin,
            "job_mix": dict(Counter(f"{j['size']}² {j['spec_name']}" for j in jobs)),
        })
    finally:
        rc = d.stop()
        result["final_stop_rc"] = rc
        (a.out / "chaos.json").write_text(json.dumps(result, indent=1, default=str))
    ok = result.get("identical") == a.jobs and not result["restart_failures"]
    print(f"chaos: {result.get('identical')}/{a.jobs} identical after "
          f"{result.get('kills_done')} kills ({result.get('kills_with_work_pending')} with work "
          f"pending); {len(result.get('problems', []))} problems; {result['seconds']:.0f} s"
          if "seconds" in result else "chaos: incomplete", flush=True)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
