"""Locust load test for an hbake daemon (hbaked serve), reusable against any deployment.

Each simulated user loops: submit a job from a weighted mix (32² to 2048², several specs,
priorities 0-100), follow its server-sent events to the final state, read the job, fetch every
output it lists and check each file's SHA-256 against the job's own listing, its hbake:job
attribute against the job's id, and the file but for that attribute (hbload.map_digest) against a
one-shot bake (`hbaked bake`) of the same input and spec made beforehand (cached per input+spec).
When the run ends, every job submitted and not yet checked is awaited and checked too, so each
submitted job ends up counted exactly once: verified, failed/canceled, lost (vanished or never
final) or mismatched.

Run (headless):
    locust -f bench/load/locustfile.py --headless --host http://127.0.0.1:8080 \
           -u 8 -r 2 --run-time 10m --stop-timeout 300 --only-summary

Knobs (environment):
    HBAKE_TOKEN           bearer token, sent as `Authorization: Bearer ...`
    HBAKE_CA_CERT         CA bundle / server certificate to trust for https:// hosts
    HBAKE_TLS_INSECURE=1  do not verify the server certificate
    HBAKE_CLIENT_CERT, HBAKE_CLIENT_KEY  client certificate, if the deployment wants one
    HBAKED                hbaked binary for the one-shot reference bakes
                          (default build/release/server/hbaked)
    HBAKE_ONESHOT=0       skip the one-shot comparison (a remote GPU deployment is not
                          bit-identical to a local CPU bake); the job's listing is still checked
    HBAKE_LOAD_CACHE      where inputs and expected hashes are cached (default build/load-cache)
    HBAKE_LOAD_MIX        weights per job kind, e.g. "tiny=60,small=25,medium=10,large=4,huge=1"
    HBAKE_LOAD_SEED       RNG seed of the mix (default 1)
    HBAKE_LOAD_RESULT     write the summary JSON here (default: none)
    HBAKE_DRAIN_SECONDS   at the end, how long to wait for unfinished jobs (default 900)
    HBAKE_JOB_TIMEOUT     a job not final this long after its submission is lost (default 900)
"""
from __future__ import annotations

import hashlib
import json
import os
import random
import sys
import threading
import time
import uuid
from collections import Counter, defaultdict
from pathlib import Path

import gevent
from locust import HttpUser, events, task

sys.path.insert(0, str(Path(__file__).resolve().parent))
import hbload  # noqa: E402

CACHE = Path(os.environ.get("HBAKE_LOAD_CACHE", hbload.REPO / "build" / "load-cache"))
ONESHOT = os.environ.get("HBAKE_ONESHOT", "1") != "0"
HBAKED = Path(os.environ.get("HBAKED", hbload.DEFAULT_HBAKED))
DRAIN_SECONDS = float(os.environ.get("HBAKE_DRAIN_SECONDS", "900"))
JOB_TIMEOUT = float(os.environ.get("HBAKE_JOB_TIMEOUT", "900"))
RESULT = os.environ.get("HBAKE_LOAD_RESULT")


def _mix():
    weights = {k.name: k.weight for k in hbload.LOCUST_KINDS}
    for part in filter(None, os.environ.get("HBAKE_LOAD_MIX", "").split(",")):
        name, w = part.split("=")
        if name not in weights:
            raise SystemExit(f"HBAKE_LOAD_MIX: unknown kind {name!r} (one of {list(weights)})")
        weights[name] = int(w)
    kinds = [k for k in hbload.LOCUST_KINDS if weights[k.name] > 0]
    return kinds, [weights[k.name] for k in kinds]


KINDS, WEIGHTS = _mix()
catalogue = hbload.Catalogue(CACHE, HBAKED if ONESHOT else None)


class Ledger:
    """Every submitted job and what became of it."""

    def __init__(self):
        self.jobs: dict[str, dict] = {}
        self.outcome: dict[str, str] = {}   # id -> verified | failed | canceled | lost | mismatch
        self.mismatches: list[dict] = []
        self.lost: list[dict] = []
        self.bad_state: list[dict] = []
        self.errors: Counter = Counter()    # (request name, status or exception) -> count
        self.latency: dict[str, list[float]] = defaultdict(list)
        self.e2e: dict[str, list[float]] = defaultdict(list)
        self.t_first = None
        self.t_start = None
        self.t_stop = None
        self.lock = threading.Lock()

    def settle(self, job_id: str, outcome: str, detail: dict | None = None):
        with self.lock:
            if job_id in self.outcome:
                return
            self.outcome[job_id] = outcome
            if outcome == "mismatch":
                self.mismatches.append(detail)
            elif outcome == "lost":
                self.lost.append(detail)
            elif outcome in ("failed", "canceled"):
                self.bad_state.append(detail)


ledger = Ledger()


@events.request.add_listener
def _on_request(request_type, name, response_time, response_length, response=None,
                exception=None, **kw):
    ledger.latency[f"{request_type} {name}"].append(response_time)
    status = getattr(response, "status_code", None) if response is not None else None
    if status is not None and status >= 400:
        ledger.errors[(f"{request_type} {name}", str(status))] += 1
    elif exception is not None and not (status and status < 400):
        # no HTTP status: name the transport error (Locust reports it as status 0)
        cause = getattr(response, "error", None) if status == 0 else None
        ledger.errors[(f"{request_type} {name}",
                       f"no response ({type(cause or exception).__name__})")] += 1


@events.init.add_listener
def _on_init(environment, **kw):
    # One-shot reference bakes before any traffic (cached across runs).
    for size, seed, spec in hbload.combos(KINDS):
        name, data = catalogue.input(size, seed)
        if ONESHOT:
            catalogue.expected(name, data, spec)


@events.test_start.add_listener
def _on_start(environment, **kw):
    ledger.t_start = time.time()


def fire(environment, request_type, name, t0, length=0, exc=None):
    environment.events.request.fire(request_type=request_type, name=name,
                                    response_time=(time.monotonic() - t0) * 1000,
                                    response_length=length, exception=exc, context={})


def verify(client, environment, job_id: str, job: dict, rec: dict) -> None:
    """Fetch every listed output; settle the job's outcome."""
    state = job.get("state")
    if state != "succeeded":
        ledger.settle(job_id, state, {"id": job_id, "state": state, "error": job.get("error"),
                                      "kind": rec["kind"], "spec": rec["spec"]})
        return
    listed = {o["file"]: o for o in job.get("outputs", [])}
    problems = []
    if ONESHOT and set(listed) != set(rec["expected"]):
        problems.append(f"files {sorted(listed)} != one-shot {sorted(rec['expected'])}")
    for fname, o in listed.items():
        url = o.get("url") or f"/v1/jobs/{job_id}/outputs/{fname}"
        r = client.get(url, name="/v1/jobs/{id}/outputs/{file}")
        if r.status_code != 200:
            problems.append(f"{fname}: GET {url} -> {r.status_code} {r.text[:200]}")
            continue
        got = hashlib.sha256(r.content).hexdigest()
        if got != o.get("sha256"):
            problems.append(f"{fname}: body {got} != listed {o.get('sha256')}")
        problems += hbload.served_map_problems(fname, r.content, job_id,
                                               rec["expected"] if ONESHOT else None)
    if problems:
        ledger.settle(job_id, "mismatch", {"id": job_id, "kind": rec["kind"],
                                           "input": rec["input"], "spec": rec["spec"],
                                           "problems": problems})
    else:
        ledger.settle(job_id, "verified")


def get_job(client, job_id):
    r = client.get(f"/v1/jobs/{job_id}", name="/v1/jobs/{id}")
    if r.status_code == 200:
        return r.json()
    return {"_status": r.status_code, "_body": r.text[:300]}


def await_final(client, job_id, deadline):
    """Polls until final; returns the job, or a dict with _status on 404 / timeout."""
    delay = 0.1
    while True:
        job = get_job(client, job_id)
        if job.get("state") in hbload.FINAL_STATES:
            return job
        if job.get("_status") == 404:
            return job
        if time.time() > deadline:
            return {"_status": "timeout", "_last": job}
        gevent.sleep(delay)
        delay = min(delay * 1.5, 2.0)


class BakeUser(HttpUser):
    """Submit -> events -> job -> outputs, one job at a time."""

    wait_time = staticmethod(lambda: random.uniform(0.0, 0.5))

    def on_start(self):
        hbload.apply_auth(self.client)
        seed = int(os.environ.get("HBAKE_LOAD_SEED", "1"))
        self.rng = random.Random(f"{seed}:{id(self)}")

    @task
    def bake(self):
        env = self.environment
        kind = self.rng.choices(KINDS, WEIGHTS)[0]
        seed = self.rng.choice(kind.seeds)
        spec_name = self.rng.choice(kind.specs)
        spec = hbload.with_priority(spec_name, self.rng.choice(hbload.PRIORITIES))
        name, data = catalogue.input(kind.size, seed)
        expected = catalogue.expected(name, data, spec).files if ONESHOT else {}
        key = uuid.uuid4().hex
        t_submit = time.monotonic()

        job_id = None
        for attempt in range(20):
            try:
                r = self.client.post("/v1/jobs", files=hbload.multipart(spec, name, data),
                                     headers={"Idempotency-Key": key}, name="/v1/jobs")
            except Exception:  # recorded by Locust; retry with the same key
                gevent.sleep(1)
                continue
            if r.status_code in (200, 202):
                job_id = r.json()["id"]
                break
            if r.status_code in (429, 503):
                gevent.sleep(float(r.headers.get("Retry-After", "1")))
                continue
            return  # a 4xx for a valid spec is an error; recorded by Locust
        if job_id is None:
            return
        rec = {"kind": kind.name, "input": name, "spec": spec, "expected": expected,
               "t_submit": time.time()}
        with ledger.lock:
            ledger.jobs[job_id] = rec
            ledger.t_first = ledger.t_first or rec["t_submit"]

        # Follow the event stream to the final state.
        final = None
        t0 = time.monotonic()
        try:
            with self.client.get(f"/v1/jobs/{job_id}/events", stream=True,
                                 name="/v1/jobs/{id}/events", timeout=(10, 60),
                                 catch_response=True) as r:
                if r.status_code == 200:
                    for event, payload in hbload.iter_sse(r):
                        if event == "state":
                            st = json.loads(payload).get("state")
                            if st in hbload.FINAL_STATES:
                                final = st
                                break
                    r.success()
                else:
                    # status 0: no response at all; r.error names the exception
                    r.failure(f"events: {r.status_code} {r.error!r}"[:300])
        except Exception as e:  # a broken stream: fall back to polling
            fire(env, "SSE", "events stream broken", t0, exc=e)
        if final:
            fire(env, "SSE", "submit..final state (events)", t_submit)

        job = await_final(self.client, job_id, rec["t_submit"] + JOB_TIMEOUT)
        if "_status" in job:
            ledger.settle(job_id, "lost", {"id": job_id, "kind": kind.name, "why": job})
            return
        rec["t_final"] = time.time()
        if final and job["state"] != final:
            ledger.errors[("SSE final state != job state", f"{final}/{job['state']}")] += 1
        verify(self.client, env, job_id, job, rec)
        fire(env, "JOB", f"end to end {kind.name} {kind.size}^2", t_submit)
        ledger.e2e[kind.name].append((time.monotonic() - t_submit) * 1000)


@events.test_stop.add_listener
def _on_stop(environment, **kw):
    ledger.t_stop = time.time()
    pending = [j for j in list(ledger.jobs) if j not in ledger.outcome]
    print(f"hbake load: run over; {len(ledger.jobs)} jobs submitted, {len(pending)} to await",
          flush=True)
    if pending:
        import requests
        s = requests.Session()
        hbload.apply_auth(s)
        host = environment.host.rstrip("/")

        class Plain:  # the same calls as the users', outside Locust's stats
            def get(self, path, name=None, **kw):
                return s.get(host + path, timeout=60, **kw)

        c = Plain()
        deadline = time.time() + DRAIN_SECONDS
        for job_id in pending:
            rec = ledger.jobs[job_id]
            try:
                job = await_final(c, job_id, min(deadline, rec["t_submit"] + JOB_TIMEOUT))
            except Exception as e:
                job = {"_status": type(e).__name__}
            if "_status" in job:
                ledger.settle(job_id, "lost", {"id": job_id, "kind": rec["kind"], "why": job})
            else:
                rec["t_final"] = time.time()
                verify(c, environment, job_id, job, rec)
    write_summary(environment)


def summary(environment) -> dict:
    outcomes = Counter(ledger.outcome.values())
    t_start = ledger.t_start or time.time()
    run_time = getattr(getattr(environment, "parsed_options", None), "run_time", None)
    end = t_start + run_time if run_time else (ledger.t_stop or time.time())
    duration = end - t_start
    # Throughput: jobs that reached a final state within the --run-time window, over its length
    # (the tail where users finish their last job and the drain are not counted).
    in_window = sum(1 for r in ledger.jobs.values() if r.get("t_final") and r["t_final"] <= end)
    requests = {}
    for name, values in sorted(ledger.latency.items()):
        requests[name] = {"count": len(values),
                          "p50_ms": hbload.percentile(values, 0.50),
                          "p95_ms": hbload.percentile(values, 0.95),
                          "p99_ms": hbload.percentile(values, 0.99),
                          "max_ms": max(values)}
    return {
        "host": environment.host,
        "users": environment.runner.target_user_count if environment.runner else None,
        "duration_s": duration,
        "submitted": len(ledger.jobs),
        "outcomes": dict(outcomes),
        "verified": outcomes.get("verified", 0),
        "lost": outcomes.get("lost", 0),
        "mismatches": outcomes.get("mismatch", 0),
        "failed_or_canceled": outcomes.get("failed", 0) + outcomes.get("canceled", 0),
        "unsettled": len([j for j in ledger.jobs if j not in ledger.outcome]),
        "final_in_window": in_window,
        "jobs_per_s": in_window / duration if duration > 0 else None,
        "final_after_window": sum(1 for r in ledger.jobs.values() if r.get("t_final", 0) > end),
        "jobs_by_kind": dict(Counter(r["kind"] for r in ledger.jobs.values())),
        "requests": requests,
        "errors": [{"request": n, "status": s, "count": c}
                   for (n, s), c in sorted(ledger.errors.items())],
        "mismatch_details": ledger.mismatches[:50],
        "lost_details": ledger.lost[:50],
        "bad_state_details": ledger.bad_state[:50],
        "oneshot": ONESHOT,
    }


def write_summary(environment):
    s = summary(environment)
    print("hbake load: " + json.dumps({k: s[k] for k in (
        "submitted", "verified", "lost", "mismatches", "failed_or_canceled", "jobs_per_s")}),
        flush=True)
    if RESULT:
        Path(RESULT).write_text(json.dumps(s, indent=1, default=str))
    if s["lost"] or s["mismatches"] or s["failed_or_canceled"] or s["unsettled"]:
        environment.process_exit_code = 1
