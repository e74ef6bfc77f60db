"""The Python client against a real hbaked on loopback (conftest.py starts it)."""
import hashlib
import json
import os
import socket
import subprocess
import sys
import textwrap
import time
import urllib.request
from datetime import datetime
from pathlib import Path

import pytest

import hbake
from hbake.client import ROUTES, _batch_names

from conftest import EXAMPLES, HBAKE, HBAKED, bumps, kill_when_some_finished, write_maps

SMALL = {"outputs": ["shadowed_normal", "ao"], "depth": 0.05, "quality": "draft"}


def rocks() -> Path:
    return EXAMPLES / "rocks.png"


def rocks_spec() -> dict:
    return json.loads((EXAMPLES / "rocks.json").read_text())


# ---- the contract -------------------------------------------------------------------------------

def test_every_route_and_field_the_client_uses_is_in_the_daemons_openapi(daemon):
    api = hbake.Client(daemon.url).openapi()
    for name, (method, path) in ROUTES.items():
        assert path in api["paths"], f"{name}: {path} is not in /v1/openapi.json"
        assert method.lower() in api["paths"][path], f"{name}: {method} {path} is not documented"
    schemas = api["components"]["schemas"]
    job = schemas["Job"]["properties"]
    # What hbake.Job reads.
    for f in ("id", "state", "progress", "outputs", "error", "plan"):
        assert f in job, f"Job.{f}"
    for f in ("fraction", "stage", "eta_seconds"):
        assert f in job["progress"]["properties"], f"Job.progress.{f}"
    for f in ("map", "file", "sha256", "url"):
        assert f in job["outputs"]["items"]["properties"], f"Job.outputs[].{f}"
    for f in ("code", "message", "field"):
        assert f in job["error"]["properties"], f"Job.error.{f}"
        assert f in schemas["Error"]["properties"]["error"]["properties"], f"Error.error.{f}"
    listing = api["paths"]["/v1/jobs"]["get"]["responses"]["200"]["content"]["application/json"]
    props = listing["schema"]["properties"]
    assert "jobs" in props and "next_page_token" in props
    params = {p["name"] for p in api["paths"]["/v1/jobs"]["get"]["parameters"]}
    assert {"state", "limit", "page_token"} <= params


# ---- submit, wait, download ---------------------------------------------------------------------

def test_submit_waits_with_progress_and_downloads_checked_maps(daemon, tmp_path):
    client = hbake.Client(daemon.url)
    seen = []
    job = client.submit(rocks(), rocks_spec())
    assert job.state in ("queued", "running", "succeeded")
    job.wait(on_progress=lambda j: seen.append((j.state, j.fraction, j.stage)), timeout=300)
    assert job.state == "succeeded", job.error
    assert seen, "on_progress was never called"
    # A stage from the first call on: the bake's, or the job's state before it has one.
    assert all(stage for _, _, stage in seen), seen
    assert seen[0][2] in ("queued", "running", "upload"), seen
    fractions = [f for s, f, _ in seen if s == "running"]
    assert fractions == sorted(fractions), "progress went backwards"
    assert job.fraction == 1.0 and job.stage == "done"
    paths = job.download(tmp_path / "out")
    assert sorted(p.name for p in paths) == sorted(o["file"] for o in job.outputs)
    # job.json beside the maps: the job as the daemon reports it, as `hbake fetch` writes it
    # (the same fields and values, keys sorted, indented by 2).
    written = (tmp_path / "out" / "job.json").read_text()
    assert json.loads(written) == job.data
    assert written == json.dumps(job.data, indent=2, sort_keys=True, ensure_ascii=False) + "\n"
    cli = subprocess.run([HBAKE, "--server", daemon.url, "fetch", job.id, "--out",
                          str(tmp_path / "cli")], capture_output=True, text=True, timeout=60)
    assert cli.returncode == 0, cli.stderr
    cli_text = (tmp_path / "cli" / "job.json").read_text()
    assert json.loads(cli_text) == json.loads(written)
    assert cli_text.splitlines()[:2] == written.splitlines()[:2]  # same layout
    assert {o["map"] for o in job.outputs} == set(rocks_spec()["outputs"])
    for o, p in zip(job.outputs, paths):
        assert hashlib.sha256(p.read_bytes()).hexdigest() == o["sha256"]
        with urllib.request.urlopen(daemon.url + o["url"]) as r:
            assert r.read() == p.read_bytes()
    assert not [p for p in (tmp_path / "out").iterdir() if p.name.endswith(".part")]
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == \
        sorted([p.name for p in paths] + ["job.json"])
    # Only some maps, and a conversion.
    only = job.download(tmp_path / "ao", maps=["ao"], format="png")
    assert [p.name for p in only] == ["ao.png"]
    assert only[0].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(hbake.HbakeError) as e:
        job.download(tmp_path / "x", maps=["curvature"])
    assert e.value.status == 404 and e.value.field == "maps"


def test_bytes_input_events_listing_and_devices(daemon):
    client = hbake.Client(daemon.url)
    job = client.submit(bumps(1), SMALL)
    events = list(job.events(timeout=60))
    assert events and events[-1] == ("state", {"id": job.id, "state": "succeeded"})
    assert all(kind in ("state", "progress") for kind, _ in events)
    assert client.job(job.id).state == "succeeded"
    assert job.id in [j.id for j in client.jobs(state="succeeded")]
    assert [j.id for j in client.jobs(limit=1)] == [client.jobs()[0].id]
    devices = client.devices()
    assert devices and all(isinstance(d, hbake.Device) for d in devices)
    assert devices[0].id and devices[0].kind in ("cpu", "gpu") and \
        devices[0].state in ("starting", "idle", "busy")
    assert devices[0].data["id"] == devices[0].id


def test_plan_bakes_nothing_and_explains_itself(daemon):
    client = hbake.Client(daemon.url)
    before = len(client.jobs())
    plan = client.plan(bumps(2), {"outputs": ["shadowed_normal"], "depth": 0.01,
                                  "scene": {"lights": [{"type": "directional",
                                                        "elevation": [60, 90]}]}})
    assert isinstance(plan, hbake.Plan)
    search = plan.stage("horizon_integrate")
    assert search.runs is False and "tan 60" in search.reason
    assert plan.seconds > 0 and plan.bytes > 0
    assert [e.name for e in plan.effects] == ["light_range"]
    with pytest.raises(KeyError):
        plan.stage("no_such_stage")
    assert len(client.jobs()) == before


# ---- errors -------------------------------------------------------------------------------------

def test_a_doubtful_input_bakes_with_warnings_in_the_job_status_and_job_json(daemon, tmp_path):
    from conftest import png16
    client = hbake.Client(daemon.url)
    job = client.submit(png16(3, 3, lambda x, y: 0.5), {"outputs": ["normal"]})
    assert len(job.warnings) == 2, job.data
    assert "3 x 3 texels, smaller than 4 x 4" in job.warnings[0]
    assert job.warnings[1].startswith("every height is 0.5")
    assert job.data["input"]["channel"] == "Y"
    assert job.wait(timeout=120).state == "succeeded"
    job.download(tmp_path / "py")
    assert json.loads((tmp_path / "py" / "job.json").read_text())["warnings"] == job.warnings
    cli = subprocess.run([HBAKE, "--server", daemon.url, "status", job.id],
                         capture_output=True, text=True, timeout=60)
    assert cli.returncode == 0, cli.stderr
    inputs = [l for l in cli.stdout.splitlines() if l.startswith("input ")]
    assert len(inputs) == 1 and inputs[0].endswith(" (channel Y)"), cli.stdout
    assert [l for l in cli.stdout.splitlines() if l.startswith("warning ")] == \
        ["warning   " + w for w in job.warnings], cli.stdout
    # A channel the image lacks (rocks.png is grey) is refused naming the image.
    with pytest.raises(hbake.HbakeError) as e:
        client.submit(EXAMPLES / "rocks.png", {"outputs": ["normal"], "channel": "G"})
    assert (e.value.status, e.value.field) == (415, "height")
    assert client.job(job.id).warnings == job.warnings


def test_refusals_raise_with_status_code_and_field(daemon, tmp_path):
    client = hbake.Client(daemon.url)
    with pytest.raises(hbake.HbakeError) as e:
        client.submit(bumps(3), {"outputs": ["ao"], "borders": "mirror"})
    assert (e.value.status, e.value.code, e.value.field) == (422, "invalid_spec", "borders")
    with pytest.raises(hbake.HbakeError) as e:
        client.submit(b"not an image at all", SMALL)
    assert e.value.status in (415, 422) and e.value.field == "height"
    with pytest.raises(hbake.HbakeError) as e:
        client.job("0000000000000000")
    assert (e.value.status, e.value.code) == (404, "not_found")
    done = client.submit(bumps(4), SMALL).wait(timeout=120)
    with pytest.raises(hbake.HbakeError) as e:
        done.cancel()
    assert (e.value.status, e.value.code) == (409, "conflict")
    with pytest.raises(hbake.HbakeError) as e:
        hbake.Client("ftp://example")
    assert e.value.field == "url"
    # Nothing listens on a port we just closed.
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    with pytest.raises(hbake.ServerUnreachable):
        hbake.Client(f"http://127.0.0.1:{port}", timeout=2).devices()


def test_idempotency_key_returns_the_first_job_and_refuses_another_body(daemon):
    client = hbake.Client(daemon.url)
    key = "py-" + os.urandom(8).hex()
    a = client.submit(bumps(5), SMALL, idempotency_key=key)
    b = client.submit(bumps(5), SMALL, idempotency_key=key)
    assert a.id == b.id
    with pytest.raises(hbake.HbakeError) as e:
        client.submit(bumps(6), SMALL, idempotency_key=key)
    assert (e.value.status, e.value.code) == (422, "idempotency_mismatch")
    a.wait(timeout=120)


def test_cancel_of_a_queued_job_and_no_maps_from_it(make_daemon, tmp_path):
    d = make_daemon("--devices", "none")  # queue only: jobs stay queued
    client = hbake.Client(d.url)
    job = client.submit(bumps(7), SMALL)
    assert job.state == "queued"
    job.cancel()
    assert job.state == "canceled"
    assert job.wait(timeout=10).state == "canceled"
    with pytest.raises(hbake.JobNotSucceeded):
        job.download(tmp_path / "none")
    with pytest.raises(TimeoutError):
        client.submit(bumps(8), SMALL).wait(timeout=1.5)


def test_cancel_of_a_running_job_returns_it_canceled(daemon):
    client = hbake.Client(daemon.url)
    job = client.submit(bumps(13, 1024), {"outputs": ["shadowed_normal", "ao"],
                                          "quality": "production"})
    events = job.events(timeout=60)
    for kind, _ in events:
        if kind == "progress":  # it runs
            break
    events.close()
    assert job.cancel() is job  # the daemon answers DELETE while the bake is still stopping
    assert job.state == "canceled" and job.done
    assert client.job(job.id).state == "canceled"


def test_wait_polls_when_the_daemon_refuses_another_event_stream(make_daemon):
    d = make_daemon("--max-streams", "1")
    client = hbake.Client(d.url)
    blocker = client.submit(bumps(9, 512), {"outputs": ["ao"], "quality": "production"})
    held = blocker.events(timeout=60)
    next(held)  # the one stream the daemon allows is open
    job = client.submit(bumps(10), SMALL)
    with pytest.raises(hbake.HbakeError) as e:
        next(job.events())
    assert (e.value.status, e.value.code) == (503, "too_many_streams")
    assert job.wait(timeout=300, poll_interval=0.2).state == "succeeded"
    held.close()
    blocker.wait(timeout=300)


def test_bearer_token(make_daemon, tmp_path):
    d = make_daemon("--auth", "token")
    out = subprocess.run([HBAKED, "token", "create", "--data-dir", str(d.data_dir), "--name",
                          "py", "--scope", "submit"], check=True, capture_output=True, text=True)
    token = next(w for w in out.stdout.split() if w.startswith("hbk_"))
    with pytest.raises(hbake.HbakeError) as e:
        hbake.Client(d.url).devices()
    assert (e.value.status, e.value.code) == (401, "unauthorized")
    with pytest.raises(hbake.HbakeError) as e:
        hbake.Client(d.url, token="hbk_" + "0" * 48).devices()
    assert e.value.status == 401
    client = hbake.Client(d.url, token=token)
    job = client.submit(bumps(11), SMALL).wait(timeout=120)
    assert job.state == "succeeded"
    assert len(job.download(tmp_path / "t")) == 2


# ---- batch --------------------------------------------------------------------------------------

BATCH_SCRIPT = textwrap.dedent("""
    import json, sys
    sys.path.insert(0, sys.argv[1])
    import hbake
    items = hbake.Client(sys.argv[2]).submit_many(sys.argv[5:], json.loads(sys.argv[3]),
                                                  sys.argv[4], jobs=2)
    print(json.dumps([{"name": i.name, "state": i.state, "cached": i.cached, "job": i.job_id,
                       "error": i.error} for i in items]))
""")


def test_submit_many_resumes_after_the_client_is_killed(daemon, tmp_path):
    maps = tmp_path / "maps"
    names = write_maps(maps, "m", 10, seed=100)
    out = tmp_path / "out"
    spec = {"outputs": ["shadowed_normal", "ao"], "depth": 0.05, "quality": "production"}
    args = [sys.executable, "-c", BATCH_SCRIPT, str(Path(hbake.__file__).parents[1]), daemon.url,
            json.dumps(spec), str(out)] + [str(maps / f"{n}.png") for n in names]
    client = hbake.Client(daemon.url)
    before = {j.id for j in client.jobs()}
    # Kill the batch once some items are complete and some are not.
    finished_before = kill_when_some_finished(subprocess.Popen(args, stdout=subprocess.PIPE), out)
    assert 3 <= len(finished_before) < len(names), finished_before
    # Run it again: everything ends succeeded, the finished items are not asked for again, and
    # no map was baked twice (the daemon holds one job per map).
    rerun = subprocess.run(args, capture_output=True, text=True, timeout=300, check=True)
    items = json.loads(rerun.stdout)
    assert [i["state"] for i in items] == ["succeeded"] * len(names), items
    assert {i["name"] for i in items if i["cached"]} == finished_before
    new_jobs = [j for j in client.jobs() if j.id not in before]
    assert len(new_jobs) == len(names), [j.id for j in new_jobs]
    for n in names:
        record = json.loads((out / n / "hbake-batch.json").read_text())
        for f in record["files"]:
            assert hashlib.sha256((out / n / f["file"]).read_bytes()).hexdigest() == f["sha256"]
    # A third run touches nothing.
    third = json.loads(subprocess.run(args, capture_output=True, text=True, timeout=120,
                                      check=True).stdout)
    assert all(i["cached"] for i in third)


def test_submit_many_reports_each_failure_and_goes_on(daemon, tmp_path):
    good, bad = tmp_path / "good.png", tmp_path / "bad.png"
    good.write_bytes(bumps(12))
    bad.write_bytes(b"\x89PNG truncated")
    updates = []
    items = hbake.Client(daemon.url).submit_many(
        [bad, good], SMALL, tmp_path / "out", jobs=2,
        on_update=lambda i: updates.append((i.name, i.state)))  # the item changes on: a copy
    assert [i.name for i in items] == ["bad", "good"]
    assert items[0].state == "error" and "height" in items[0].error
    assert items[1].state == "succeeded" and len(items[1].files) == 2
    assert items[1].obtained == "baked" and items[1].bake_seconds > 0
    assert items[0].obtained is None  # refused: it never had a job
    # Each item's final state is reported once, as its last update.
    finals = [u for u in updates if u[1] in ("succeeded", "failed", "canceled", "error")]
    assert sorted(finals) == [("bad", "error"), ("good", "succeeded")], updates
    assert [u for u in updates if u[0] == "good"][-1] == ("good", "succeeded")


def test_submit_many_reattaches_the_job_its_key_finds_and_reports_it_once(daemon, tmp_path):
    height = tmp_path / "again.png"
    height.write_bytes(bumps(14))
    client = hbake.Client(daemon.url)
    first = client.submit(height, SMALL, idempotency_key=hbake.batch_key(height.read_bytes(),
                                                                           SMALL)).wait(timeout=120)
    assert first.state == "succeeded"
    states = []
    items = client.submit_many([height], SMALL, tmp_path / "out",
                               on_update=lambda i: states.append(i.state))
    item = items[0]
    assert (item.state, item.obtained, item.job_id) == ("succeeded", "reattached", first.id)
    start, end = (datetime.fromisoformat(first.data[k].replace("Z", "+00:00")).timestamp()
                  for k in ("started_at", "finished_at"))
    assert item.bake_seconds == pytest.approx(end - start)  # the job's, not this wait
    assert states == ["succeeded"], states
    assert sorted(p.name for p in item.files) == sorted(o["file"] for o in first.outputs)
    # Run again: skipped, its maps as files (not its records).
    again = client.submit_many([height], SMALL, tmp_path / "out")[0]
    assert (again.obtained, again.cached, again.bake_seconds) == ("skipped", True, None)
    assert sorted(p.name for p in again.files) == sorted(p.name for p in item.files)


def test_batch_folder_names_are_unique_ignoring_case():
    names = [n for _, n in _batch_names(["x/a.png", "y/a.tif", "z/a-2.png", "Rock.png",
                                         "rock.exr", b"bytes"])]
    assert names == ["a", "a-2", "a-2-2", "Rock", "rock-2", "item6"]


def test_submit_many_bakes_again_a_map_whose_earlier_job_was_canceled(daemon, tmp_path):
    height = tmp_path / "big.png"
    height.write_bytes(bumps(400, 1024))
    spec = {"outputs": ["shadowed_normal", "ao"], "quality": "production"}
    client = hbake.Client(daemon.url)
    first = client.submit(height, spec, idempotency_key=hbake.batch_key(height.read_bytes(), spec))
    first.cancel()
    assert first.wait(timeout=120).state == "canceled"
    items = client.submit_many([height], spec, tmp_path / "out")
    assert items[0].state == "succeeded", items[0].error
    assert items[0].job_id != first.id
    with pytest.raises(hbake.HbakeError) as e:
        client.job(first.id)
    assert e.value.status == 404  # the canceled job was purged, not kept beside the new one


# ---- reference documentation --------------------------------------------------------------------

def test_help_reads_as_reference_documentation():
    import inspect
    import pydoc
    for cls in (hbake.Client, hbake.Job, hbake.BatchItem, hbake.Device, hbake.Plan,
                hbake.PlanStage, hbake.PlanEffect, hbake.HbakeError):
        assert inspect.getdoc(cls), cls
        for name, member in vars(cls).items():
            if name.startswith("_") or not (callable(member) or isinstance(member, property)
                                            or isinstance(member, classmethod)):
                continue
            assert inspect.getdoc(member), f"{cls.__name__}.{name} has no docstring"
    for cls in (hbake.BatchItem, hbake.Device, hbake.Plan, hbake.PlanStage, hbake.PlanEffect):
        doc = inspect.getdoc(cls)
        for f in cls.__dataclass_fields__:
            assert f"{f}:" in doc, f"{cls.__name__}.{f} is not described"
    text = pydoc.render_doc(hbake.Client, renderer=pydoc.plaintext)
    for call in ("submit", "plan", "job", "jobs", "devices", "submit_many", "openapi"):
        assert f"{call}(self" in text
    assert "Initialize self" not in text and "which see" not in text


def test_device_and_plan_fields_are_the_daemons(daemon):
    schemas = hbake.Client(daemon.url).openapi()["components"]["schemas"]
    device = set(hbake.Device.__dataclass_fields__) - {"data"}
    assert device == set(schemas["Device"]["properties"])
    plan = schemas["Plan"]["properties"]
    assert set(hbake.Plan.__dataclass_fields__) - {"data"} == set(plan)
    assert set(hbake.PlanStage.__dataclass_fields__) == set(plan["stages"]["items"]["properties"])
    assert set(hbake.PlanEffect.__dataclass_fields__) == \
        set(plan["effects"]["items"]["properties"])


# ---- notifications ------------------------------------------------------------------------------

def test_a_job_with_notify_is_posted_signed_to_the_url_when_it_ends(make_daemon, tmp_path):
    import hmac
    import threading
    from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
    calls = []

    class Hook(BaseHTTPRequestHandler):
        def do_POST(self):
            body = self.rfile.read(int(self.headers["Content-Length"]))
            calls.append((dict(self.headers), body))
            self.send_response(204)
            self.end_headers()

        def log_message(self, *args):
            pass

    server = ThreadingHTTPServer(("127.0.0.1", 0), Hook)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    key = "python-test-key-0123456789abcdef"
    (tmp_path / "key").write_text(key + "\n")
    d = make_daemon("--notify-allow", "127.0.0.1", "--notify-secret-file", str(tmp_path / "key"))
    client = hbake.Client(d.url)
    url = f"http://127.0.0.1:{server.server_address[1]}/done"
    try:
        job = client.submit(EXAMPLES / "rocks.png", {"outputs": ["normal"]}, notify=url)
        assert job.notify == url
        assert job.wait(timeout=120).state == "succeeded"
        items = client.submit_many([EXAMPLES / "rocks.png"], {"outputs": ["ao"], "quality": "draft"},
                                   tmp_path / "batch", notify=url)
        assert [i.state for i in items] == ["succeeded"]
        for _ in range(100):
            if len(calls) >= 2:
                break
            time.sleep(0.1)
        ended = {json.loads(body)["id"]: (headers, body) for headers, body in calls}
        assert set(ended) == {job.id, items[0].job_id}
        for headers, body in ended.values():
            mac = hmac.new(key.encode(), headers["X-Hbake-Timestamp"].encode() + b"." + body,
                           hashlib.sha256).hexdigest()
            assert hmac.compare_digest(headers["X-Hbake-Signature"], "sha256=" + mac)
            assert json.loads(body)["state"] == "succeeded"
        # A host the daemon does not allow is refused, naming the field.
        with pytest.raises(hbake.HbakeError) as e:
            client.submit(EXAMPLES / "rocks.png", {"outputs": ["normal"]},
                          notify="http://192.0.2.1/done")
        assert (e.value.status, e.value.field) == (422, "notify")
    finally:
        server.shutdown()
