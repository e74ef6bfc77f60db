"""`hbake submit DIR --out DIR --jobs N` (the C++ client's batch) against a real daemon: resume
after the client is killed half way, and one line per map in the summary."""
import hashlib
import json
import signal
import subprocess
import time
from datetime import datetime

import hbake

from conftest import HBAKE, bumps, kill_when_some_finished, write_maps


def bake_seconds(job: dict) -> float:
    """A job's time on its worker, from the timestamps the daemon reports."""
    def t(s: str) -> float:
        return datetime.fromisoformat(s.replace("Z", "+00:00")).timestamp()
    return t(job["finished_at"]) - t(job["started_at"])


def interrupt_when_some_finished(proc: subprocess.Popen, out, at_least: int = 1,
                                 timeout: float = 240):
    """SIGINTs a batch client once `at_least` of its maps left their record; returns its exit
    code, stdout and stderr."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and len(list(out.glob("*/hbake-batch.json"))) < at_least:
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    return proc.returncode, stdout, stderr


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
    # Each map says how it was got: skipped (its folder had it) with no bake time, or its job
    # found again by its key (the killed run's), with the job's own time on its worker.
    assert {i["name"] for i in items if i["obtained"] == "skipped"} == finished_before
    assert all(i["bake_seconds"] is None and i["job"] is None
               for i in items if i["obtained"] == "skipped")
    reattached = [i for i in items if i["obtained"] == "reattached"]
    assert reattached and {i["obtained"] for i in items} <= {"skipped", "reattached", "baked"}
    for i in reattached:
        assert abs(i["bake_seconds"] - bake_seconds(client.job(i["job"]).data)) < 1e-6
    new_jobs = [j for j in client.jobs() if j.id not in before]
    assert len(new_jobs) == len(names)  # the killed run's jobs were found again, not re-baked
    for n in names:
        record = json.loads((out / n / "hbake-batch.json").read_text())
        job = client.job(record["job"])
        assert {o["file"]: o["sha256"] for o in job.outputs} == \
            {f["file"]: f["sha256"] for f in record["files"]}
        for f in record["files"]:
            assert hashlib.sha256((out / n / f["file"]).read_bytes()).hexdigest() == f["sha256"]

    # The text summary: one row per map, then the totals.
    table = subprocess.run(args, capture_output=True, text=True, timeout=120)
    assert table.returncode == 0
    rows = table.stdout.strip().splitlines()
    assert rows[0].split() == ["NAME", "STATE", "OBTAINED", "BAKE_S", "ERROR"]
    assert [r.split()[0] for r in rows[1:-1]] == names
    assert all(r.split()[1:] == ["succeeded", "skipped", "-"] for r in rows[1:-1])
    assert rows[-1] == f"{len(names)} maps: {len(names)} succeeded; {len(names)} skipped; " \
                      "0.0 s baking"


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


def batch_args(daemon, maps, out, *extra):
    # 96 directions: a large map bakes for seconds (about 4 s at 1024² here), a small one at once.
    return [HBAKE, "--server", daemon.url, "submit", str(maps), "--outputs", "shadowed_normal,ao",
            "--directions", "96", "--out", str(out), "--jobs", "2", "--json", *extra]


def small_then_big(folder, prefix: str, big: int, seed: int) -> list:
    """One small map, then `big` large ones (seconds each on the test daemon's one CPU device):
    with two in flight, when the small one's record appears the first large one is baking and
    the second waits in the queue. Returns the names, sorted."""
    names = write_maps(folder, prefix + "0_", 1, seed=seed, size=64)
    names += write_maps(folder, prefix + "1_", big, seed=seed + 1, size=BIG)
    return sorted(names)


# The large maps' size: seconds of baking each, so an interrupt finds them in flight.
BIG = 1024


def test_cli_batch_ctrl_c_cancels_its_jobs_in_flight_and_says_how_to_resume(daemon, tmp_path):
    maps, out = tmp_path / "maps", tmp_path / "out"
    names = small_then_big(maps, "int", 2, seed=700)
    client = hbake.Client(daemon.url)
    proc = subprocess.Popen(batch_args(daemon, maps, out), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    code, stdout, stderr = interrupt_when_some_finished(proc, out)
    assert code == 130, stderr
    items = json.loads(stdout)  # the summary so far, every map
    assert [i["name"] for i in items] == names
    done = [i for i in items if i["state"] == "succeeded"]
    in_flight = [i for i in items if i["job"] and i["state"] != "succeeded"]
    assert done and in_flight, items
    assert f"{len(done)}/{len(names)} done \u2014 run the same command to resume" in stderr
    # No job of this batch is left queued or running on the daemon.
    for i in in_flight:
        assert i["state"] == "canceled" and i["error"] == "interrupted: canceled", i
        assert client.job(i["job"]).state == "canceled"
    assert all(i["state"] == "pending" and i["obtained"] is None
               for i in items if not i["job"])

    # The rerun finishes the batch: the maps it had are skipped, the canceled ones baked again.
    rerun = subprocess.run(batch_args(daemon, maps, out), capture_output=True, text=True,
                           timeout=300)
    assert rerun.returncode == 0, rerun.stderr
    again = {i["name"]: i for i in json.loads(rerun.stdout)}
    assert all(i["state"] == "succeeded" for i in again.values())
    assert {n for n, i in again.items() if i["obtained"] == "skipped"} == \
        {i["name"] for i in done}
    for i in in_flight:
        assert again[i["name"]]["obtained"] == "baked" and again[i["name"]]["job"] != i["job"]


def test_cli_batch_ctrl_c_with_keep_running_leaves_the_jobs_for_the_rerun(daemon, tmp_path):
    maps, out = tmp_path / "maps", tmp_path / "out"
    names = small_then_big(maps, "keep", 2, seed=800)
    client = hbake.Client(daemon.url)
    proc = subprocess.Popen(batch_args(daemon, maps, out, "--keep-running"),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    code, stdout, stderr = interrupt_when_some_finished(proc, out)
    assert code == 130, stderr
    items = json.loads(stdout)
    left = [i for i in items if i["job"] and i["state"] != "succeeded"]
    assert left, items
    for i in left:
        assert i["state"] in ("queued", "running"), i
        assert i["error"] == f"interrupted: left {i['state']} on the server"
        assert client.job(i["job"]).state != "canceled"
    assert "--keep-running" in stderr and "run the same command to resume" in stderr
    rerun = subprocess.run(batch_args(daemon, maps, out, "--keep-running"), capture_output=True,
                           text=True, timeout=300)
    assert rerun.returncode == 0, rerun.stderr
    again = {i["name"]: i for i in json.loads(rerun.stdout)}
    assert sorted(again) == names
    for i in left:
        got = again[i["name"]]
        assert (got["obtained"], got["job"]) == ("reattached", i["job"])
        assert abs(got["bake_seconds"] - bake_seconds(client.job(i["job"]).data)) < 1e-6
