"""Batch submission (Client.submit_many): one spec over many height maps, resumable by the
Idempotency-Key of each item and the record its folder keeps."""
import hashlib
import json
import os
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import (TYPE_CHECKING, Any, Callable, Dict, Iterable, List, Optional, Sequence, Tuple,
                    Union)

from .errors import HbakeError
from .files import _atomic_write, _safe_file_name, _sha256_file
from .job import JOB_RECORD
from .transport import ImageInput, _read_image, normalised_spec

if TYPE_CHECKING:
    from .client import Client
    from .job import Job

_BATCH_RECORD = "hbake-batch.json"


def batch_key(height: bytes, spec: Dict[str, Any]) -> str:
    """The Idempotency-Key of a batch item: SHA-256 of the height map's SHA-256 and the
    normalised spec. Re-running a batch sends the same keys, so the daemon answers with the jobs
    it already has instead of baking them again."""
    digest = hashlib.sha256()
    digest.update(hashlib.sha256(height).hexdigest().encode())
    digest.update(b"\n")
    digest.update(normalised_spec(spec).encode())
    return "hbake-batch-" + digest.hexdigest()


@dataclass
class BatchItem:
    """One input of Client.submit_many, as the batch goes and as it ended.

    on_update sees an item on every change while it is in flight (``queued``, ``running``) and
    once more, last, in its final state: ``succeeded`` (its maps in its folder), ``failed``,
    ``canceled`` (the job's) or ``error`` (the client's: a refused submission, a broken
    download).

    Attributes:
        path: the height map's file (None for bytes).
        name: its folder's name under out_dir (the file's stem, made unique).
        state: as above; ``pending`` before it starts.
        obtained: how its maps were got: ``baked`` (a job this batch submitted), ``reattached``
            (the daemon's job for its key, from an earlier run, taken up instead of baked
            again), ``skipped`` (its folder already held them; nothing asked of the daemon);
            None while it has no job, or when its submission failed. The C++ client's batch
            table shows the same.
        job_id: its job's id (None for a skipped item).
        fraction: the bake's progress, 0.0 to 1.0.
        stage: the bake's stage (Job.stage), ``""`` before it has a job.
        bake_seconds: the job's time on its worker (its ``finished_at`` - ``started_at``), not
            the batch's wait; None for a skipped item or a job that never started.
        seconds: the wall-clock seconds this run spent on the item.
        error: why it did not succeed, or None.
        cached: the same as ``obtained == "skipped"``.
        files: the maps in its folder (job.json and hbake-batch.json are beside them).
    """
    path: Optional[Path]
    name: str
    state: str = "pending"
    job_id: Optional[str] = None
    fraction: float = 0.0
    stage: str = ""
    seconds: float = 0.0
    error: Optional[str] = None
    cached: bool = False
    files: List[Path] = field(default_factory=list)
    obtained: Optional[str] = None
    bake_seconds: Optional[float] = None


def _utc(timestamp: Optional[str]) -> Optional[float]:
    """The daemon's UTC timestamp (``2026-12-13T23:10:00.123Z``) as seconds since the epoch."""
    if not isinstance(timestamp, str) or not timestamp.endswith("Z"):
        return None
    try:
        return datetime.fromisoformat(timestamp[:-1] + "+00:00").timestamp()
    except ValueError:
        return None


def _bake_seconds(job: "Job") -> Optional[float]:
    start, end = _utc(job.data.get("started_at")), _utc(job.data.get("finished_at"))
    return None if start is None or end is None else end - start


def _batch_names(heights: Iterable[ImageInput]) -> List[Tuple[ImageInput, str]]:
    """Each input with its folder name: the file's stem, made unique ignoring case (``-2``,
    ``-3``... appended until it is), as the C++ client's batch_names."""
    taken = set()
    out = []
    for i, h in enumerate(heights):
        base = f"item{i + 1}" if isinstance(h, (bytes, bytearray)) else Path(os.fspath(h)).stem
        if base in ("", ".", ".."):
            base = f"item{i + 1}"
        name, n = base, 2
        while name.lower() in taken:
            name, n = f"{base}-{n}", n + 1
        taken.add(name.lower())
        out.append((h, name))
    return out


def _submit_with_retry(client: "Client", height: ImageInput, spec: Dict[str, Any], key: str,
                       notify: Optional[str], attempts: int = 30) -> Tuple["Job", bool]:
    """Client._submit(): the job and whether the daemon already had it for the key, waiting out
    429 and 503 answers (queue full, rate limited, draining, busy) as Retry-After says (1 s
    when it does not)."""
    for attempt in range(1, attempts + 1):
        try:
            return client._submit(height, spec, key, None, notify)
        except HbakeError as e:
            if e.status not in (429, 503) or attempt == attempts:
                raise
            time.sleep(min(30.0, max(1.0, e.retry_after or 1.0)))
    raise AssertionError("unreachable")


def _batch_done(folder: Path, key: str) -> bool:
    """The folder holds a finished item with this key: its record and every file it lists,
    with the recorded SHA-256."""
    try:
        record = json.loads((folder / _BATCH_RECORD).read_text())
        if record.get("key") != key:
            return False
        return all(_sha256_file(folder / _safe_file_name(f["file"])) == f["sha256"]
                   for f in record["files"])
    except (OSError, ValueError, KeyError, TypeError, AttributeError, HbakeError):
        return False


def _batch_record(folder: Path, key: str, job: "Job") -> None:
    files = [{"file": o.get("file", ""), "sha256": o.get("sha256", "")} for o in job.outputs]
    _atomic_write(folder / _BATCH_RECORD,
                  json.dumps({"key": key, "job": job.id, "files": files}, indent=1).encode())


def _bake_item(client: "Client", item: BatchItem, source: ImageInput, spec: Dict[str, Any],
               out: Path, report: Callable[[BatchItem], None], maps: Optional[Sequence[str]],
               timeout: Optional[float], notify: Optional[str]) -> None:
    """One item of the batch, start to end: skipped where an earlier run left its maps in its
    folder, else submitted, followed (each change while in flight reported) and downloaded,
    with its record. The final state is left for run_batch to report, once."""
    content, _ = _read_image(source, item.name)
    key = batch_key(content, spec)
    folder = out / item.name
    if _batch_done(folder, key):
        item.state, item.cached, item.obtained = "succeeded", True, "skipped"
        item.files = sorted(p for p in folder.iterdir()
                            if p.is_file() and p.name not in (_BATCH_RECORD, JOB_RECORD))
        return
    height = content if item.path is None else item.path
    job, existing = _submit_with_retry(client, height, spec, key, notify)
    # The key finds an earlier run's job in any state: one that failed or was
    # canceled is removed and baked again (the batch is re-run to get its maps).
    if existing and job.state in ("failed", "canceled"):
        job.purge()
        job, existing = _submit_with_retry(client, height, spec, key, notify)
    item.job_id, item.obtained = job.id, "reattached" if existing else "baked"

    def progress(j: "Job") -> None:
        item.fraction, item.stage = j.fraction, j.stage
        if not j.done:  # the end is reported once, after the download
            item.state = j.state
            report(item)

    progress(job)
    job.wait(on_progress=progress, timeout=timeout)
    item.state, item.bake_seconds = job.state, _bake_seconds(job)
    if job.state != "succeeded":
        err = job.error or {}
        item.error = err.get("message") or f"the job was {job.state}"
        return
    item.files = job.download(folder, maps=maps)
    _batch_record(folder, key, job)
    item.fraction = 1.0


def run_batch(client: "Client", heights: Iterable[ImageInput], spec: Dict[str, Any],
              out_dir: Union[str, "os.PathLike[str]"], jobs: int,
              on_update: Optional[Callable[[BatchItem], None]],
              maps: Optional[Sequence[str]], timeout: Optional[float],
              notify: Optional[str] = None) -> List[BatchItem]:
    """Client.submit_many: its arguments, its items."""
    if jobs < 1:
        raise HbakeError("jobs must be at least 1", field="jobs")
    out = Path(os.fspath(out_dir))
    sources = list(heights)
    items = [BatchItem(Path(os.fspath(h)) if not isinstance(h, (bytes, bytearray)) else None,
                       name) for h, name in _batch_names(sources)]
    lock = threading.Lock()

    def report(item: BatchItem) -> None:
        if on_update:
            with lock:
                on_update(item)

    def run(index: int) -> None:
        item = items[index]
        start = time.monotonic()
        try:
            _bake_item(client, item, sources[index], spec, out, report, maps, timeout, notify)
        except HbakeError as e:
            item.state, item.error = "error", str(e)
        except Exception as e:  # noqa: BLE001 - one item's failure must not lose the batch
            item.state, item.error = "error", f"{e.__class__.__name__}: {e}"
        finally:
            item.seconds = time.monotonic() - start
            report(item)

    with ThreadPoolExecutor(max_workers=jobs) as pool:
        list(pool.map(run, range(len(items))))
    return items
