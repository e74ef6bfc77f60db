"""`hbake submit DIR --out DIR --jobs N` (the C++ client's batch) against a real daemon: resume
after the client is killed half way, and one line per map in the summary."""
import hashlib
import json
import os
import subprocess

import hbake

from conftest import REPO, bumps, kill_when_some_finished, write_maps

HBAKE = os.environ.get("HBAKE_CLIENT", str(REPO / "build" / "release" / "client" / "hbake"))


def test_cli_batch_resumes_after_a_kill_and_bakes_nothing_twice(daemon, tmp_path):
    maps = tmp_path / "maps"
    names = write_maps(maps, "tile_", 10, seed=200)
    (maps / "notes.txt").write_text("not a height map: a folder's other files are left alone")
    out = tmp_path / "out"
    args = [HBAKE, "--server", daemon.url, "submit", str(maps), "--outputs", "shadowed_normal,ao",
            "--quality", "production", "--out", str(out), "--jobs", "2"]
    client = hbake.Client(daemon.url)
    before = {j.id for j in client.jobs()}
    finished_before = kill_when_some_finished(
        subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL), out)
    assert 3 <= len(finished_before) < len(names), finished_before

    rerun = subprocess.run(args + ["--json"], capture_output=True, text=True, timeout=300)
    assert rerun.returncode == 0, rerun.stderr
    items = json.loads(rerun.stdout)
    assert [i["name"] for i in items] == names  # sorted, the .txt skipped
    assert all(i["state"] == "succeeded" for i in items), items
    assert {i["name"] for i in items if i["cached"]} == finished_before
    new_jobs = [j for j in client.jobs() if j.id not in before]
    assert len(new_jobs) == len(names)  # the killed run's jobs were found again, not re-baked
    for n in names:
        record = json.loads((out / n / "hbake-batch.json").read_text())
        job = client.job(record["job"])
        assert {o["file"]: o["sha256"] for o in job.outputs} == \
            {f["file"]: f["sha256"] for f in record["files"]}
        for f in record["files"]:
            assert hashlib.sha256((out / n / f["file"]).read_bytes()).hexdigest() == f["sha256"]

    # The text summary: one row per map.
    table = subprocess.run(args, capture_output=True, text=True, timeout=120)
    assert table.returncode == 0
    rows = table.stdout.strip().splitlines()
    assert rows[0].split()[:3] == ["NAME", "STATE", "SECONDS"]
    assert [r.split()[0] for r in rows[1:]] == names
    assert all(r.split()[1] == "done" for r in rows[1:])


def test_cli_batch_says_what_failed_and_exits_1(daemon, tmp_path):
    good = tmp_path / "good.png"
    good.write_bytes(bumps(300))
    bad = tmp_path / "bad.png"
    bad.write_bytes(b"\x89PNG\r\n\x1a\n truncated")
    run = subprocess.run([HBAKE, "--server", daemon.url, "submit", str(good), str(bad),
                          "--outputs", "ao", "--out", str(tmp_path / "out"), "--json"],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 1
    items = {i["name"]: i for i in json.loads(run.stdout)}
    assert items["good"]["state"] == "succeeded"
    assert items["bad"]["state"] == "error" and "height" in items["bad"]["error"]
    # Usage errors before anything is sent: no --out, a path that names nothing.
    no_out = subprocess.run([HBAKE, "--server", daemon.url, "submit", str(good), str(bad)],
                            capture_output=True, text=True, timeout=30)
    assert no_out.returncode == 2 and "--out" in no_out.stderr
    nothing = subprocess.run([HBAKE, "--server", daemon.url, "submit",
                              str(tmp_path / "none*.png"), "--out", str(tmp_path / "o")],
                             capture_output=True, text=True, timeout=30)
    assert nothing.returncode == 2 and "matches no file" in nothing.stderr


def test_cli_batch_bakes_again_a_map_whose_earlier_job_was_canceled(daemon, tmp_path):
    maps = tmp_path / "maps"
    names = write_maps(maps, "big", 1, seed=500, size=1024)
    height = maps / f"{names[0]}.png"
    client = hbake.Client(daemon.url)
    # The key `hbake submit` derives for this file and spec (--outputs ao --quality production
    # normalises to the same JSON as this dict).
    spec = {"outputs": ["ao"], "quality": "production"}
    first = client.submit(height, spec, idempotency_key=hbake.batch_key(height.read_bytes(), spec))
    first.cancel()
    assert first.wait(timeout=120).state == "canceled"
    run = subprocess.run([HBAKE, "--server", daemon.url, "submit", str(maps), "--outputs", "ao",
                          "--quality", "production", "--out", str(tmp_path / "out"), "--json"],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    item = json.loads(run.stdout)[0]
    assert item["state"] == "succeeded" and item["job"] != first.id
