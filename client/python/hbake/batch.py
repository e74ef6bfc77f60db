"""Batch submission (Client.submit_many): one spec over many height maps, resumable by the
Idempotency-Key of each item and the record its folder keeps."""
import hashlib
import json
import os
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import (TYPE_CHECKING, Any, Callable, Dict, Iterable, List, Optional, Sequence, Tuple,
                    Union)

from .errors import HbakeError
from .files import _atomic_write, _safe_file_name, _sha256_file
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
    """One input of Client.submit_many: its state as the batch goes (``queued``, ``running``,
    then ``succeeded``, ``failed``, ``canceled`` or ``error``)."""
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
                       attempts: int = 30) -> "Job":
    """submit(), waiting out 429 and 503 answers (queue full, rate limited, draining, busy) as
    Retry-After says (1 s when it does not)."""
    for attempt in range(1, attempts + 1):
        try:
            return client.submit(height, spec, idempotency_key=key)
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
               timeout: Optional[float]) -> None:
    """One item of the batch, start to end: skipped where an earlier run left its maps in its
    folder, else submitted, followed (each change reported) and downloaded, with its record."""
    content, _ = _read_image(source, item.name)
    key = batch_key(content, spec)
    folder = out / item.name
    if _batch_done(folder, key):
        item.state, item.cached = "succeeded", True
        item.files = sorted(p for p in folder.iterdir()
                            if p.is_file() and p.name != _BATCH_RECORD)
        return
    height = content if item.path is None else item.path
    job = _submit_with_retry(client, height, spec, key)
    # The key finds an earlier run's job in any state: one that failed or was
    # canceled is removed and baked again (the batch is re-run to get its maps).
    if job.state in ("failed", "canceled"):
        job.purge()
        job = _submit_with_retry(client, height, spec, key)
    item.job_id, item.state = job.id, job.state
    report(item)

    def progress(j: "Job") -> None:
        item.state, item.fraction, item.stage = j.state, j.fraction, j.stage
        report(item)

    job.wait(on_progress=progress, timeout=timeout)
    item.state = job.state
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
              maps: Optional[Sequence[str]], timeout: Optional[float]) -> List[BatchItem]:
    """Client.submit_many (which see)."""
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
            _bake_item(client, item, sources[index], spec, out, report, maps, timeout)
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
