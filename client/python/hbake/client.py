"""The hbake HTTP API (docs/api.md) as Python objects: Client, Job, batch submission.

Standard library only (urllib, json, hashlib, threading), so the module loads inside the Python
that Blender, Houdini, Maya, Nuke or Substance bundle (3.9 or newer).
"""
import hashlib
import http.client
import json
import os
import socket
import ssl
import tempfile
import threading
import time
import urllib.error
import urllib.parse
import urllib.request
import uuid
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import (Any, Callable, Dict, Iterable, Iterator, List, Optional, Sequence, Tuple,
                    Union)

from .errors import HbakeError, JobNotSucceeded, ServerUnreachable

ImageInput = Union[str, "os.PathLike[str]", bytes]
FINAL_STATES = ("succeeded", "failed", "canceled")
_CHUNK = 1 << 16

# Every route this client calls (method, path template): the code builds its requests from this
# table, and tests/test_client.py checks it against the daemon's GET /v1/openapi.json.
ROUTES: Dict[str, Tuple[str, str]] = {
    "submit": ("POST", "/v1/jobs"),
    "plan": ("POST", "/v1/plans"),
    "jobs": ("GET", "/v1/jobs"),
    "job": ("GET", "/v1/jobs/{id}"),
    "cancel": ("DELETE", "/v1/jobs/{id}"),
    "events": ("GET", "/v1/jobs/{id}/events"),
    "output": ("GET", "/v1/jobs/{id}/outputs/{file}"),
    "devices": ("GET", "/v1/devices"),
    "openapi": ("GET", "/v1/openapi.json"),
}


def _route(name: str, **params: str) -> Tuple[str, str]:
    """(method, path) of ROUTES[name] with its {parameters} filled in, percent-encoded."""
    method, path = ROUTES[name]
    for key, value in params.items():
        path = path.replace("{" + key + "}", urllib.parse.quote(value, safe=""))
    return method, path


def normalised_spec(spec: Dict[str, Any]) -> str:
    """The spec as canonical JSON text (sorted keys, no spaces): the same spec, the same text."""
    return json.dumps(spec, sort_keys=True, separators=(",", ":"), ensure_ascii=False)


def batch_key(height: bytes, spec: Dict[str, Any]) -> str:
    """The Idempotency-Key of a batch item: SHA-256 of the height map's SHA-256 and the
    normalised spec. Re-running a batch sends the same keys, so the daemon answers with the jobs
    it already has instead of baking them again."""
    digest = hashlib.sha256()
    digest.update(hashlib.sha256(height).hexdigest().encode())
    digest.update(b"\n")
    digest.update(normalised_spec(spec).encode())
    return "hbake-batch-" + digest.hexdigest()


def _read_image(image: ImageInput, default_name: str) -> Tuple[bytes, str]:
    if isinstance(image, (bytes, bytearray, memoryview)):
        return bytes(image), default_name
    path = Path(os.fspath(image))
    return path.read_bytes(), path.name


def _multipart(parts: Sequence[Tuple[str, Optional[str], str, bytes]]) -> Tuple[bytes, str]:
    """multipart/form-data body of (name, filename or None, content type, bytes) parts."""
    boundary = "hbake-" + uuid.uuid4().hex
    out = bytearray()
    for name, filename, content_type, data in parts:
        out += f"--{boundary}\r\n".encode()
        disposition = f'form-data; name="{name}"'
        if filename is not None:
            safe = filename.replace("\\", "_").replace('"', "_").replace("\r", "_").replace("\n", "_")
            disposition += f'; filename="{safe}"'
        out += f"Content-Disposition: {disposition}\r\n".encode("utf-8")
        out += f"Content-Type: {content_type}\r\n\r\n".encode()
        out += data
        out += b"\r\n"
    out += f"--{boundary}--\r\n".encode()
    return bytes(out), f"multipart/form-data; boundary={boundary}"


def _error_from(status: int, body: bytes, headers: Any) -> HbakeError:
    retry = None
    if headers is not None and headers.get("Retry-After"):
        try:
            retry = float(headers.get("Retry-After"))
        except ValueError:
            retry = None
    try:
        err = json.loads(body.decode("utf-8")).get("error", {})
        return HbakeError(err.get("message", f"HTTP {status}"), status, err.get("code", ""),
                          err.get("field", "") or "", retry)
    except (ValueError, AttributeError):
        text = body.decode("utf-8", "replace").strip()
        return HbakeError(text or f"HTTP {status}", status, "", "", retry)


class Client:
    """A connection to one hbake daemon.

    url: ``http://host:port`` or ``https://...`` (default ``$HBAKE_SERVER`` or
    ``http://127.0.0.1:8080``); token: the bearer token of ``--auth token`` daemons (default
    ``$HBAKE_TOKEN``); ca_cert: a PEM file for a private CA (default ``$HBAKE_CA_CERT``);
    timeout: seconds for one request (uploads and downloads: per socket operation).
    """

    def __init__(self, url: Optional[str] = None, token: Optional[str] = None,
                 timeout: float = 30.0, ca_cert: Optional[str] = None):
        self.url = (url or os.environ.get("HBAKE_SERVER") or "http://127.0.0.1:8080").rstrip("/")
        parsed = urllib.parse.urlparse(self.url)
        if parsed.scheme not in ("http", "https") or not parsed.netloc:
            raise HbakeError(f"server URL must be http://host:port or https://host:port, "
                             f"not '{self.url}'", field="url")
        self.token = token if token is not None else os.environ.get("HBAKE_TOKEN") or None
        self.timeout = timeout
        ca = ca_cert or os.environ.get("HBAKE_CA_CERT")
        self._ssl = ssl.create_default_context(cafile=ca) if parsed.scheme == "https" else None

    # ---- HTTP --------------------------------------------------------------------------------

    def _open(self, method: str, path: str, body: Optional[bytes] = None,
              headers: Optional[Dict[str, str]] = None, timeout: Optional[float] = None):
        """The raw response (caller closes it); error answers raise HbakeError, no answer
        ServerUnreachable. A 304 answer is returned, not raised."""
        h = {"Accept": "application/json"}
        if self.token:
            h["Authorization"] = f"Bearer {self.token}"
        h.update(headers or {})
        req = urllib.request.Request(self.url + path, data=body, method=method, headers=h)
        try:
            return urllib.request.urlopen(req, timeout=timeout or self.timeout, context=self._ssl)
        except urllib.error.HTTPError as e:
            if e.code == 304:
                return e
            try:
                payload = e.read()
            except OSError:
                payload = b""
            raise _error_from(e.code, payload, e.headers) from None
        except urllib.error.URLError as e:
            raise ServerUnreachable(f"cannot reach {self.url}: {e.reason}") from None
        except (ConnectionError, socket.timeout, TimeoutError, http.client.HTTPException) as e:
            raise ServerUnreachable(f"no answer from {self.url}: {e!r}") from None

    def _json(self, method: str, path: str, body: Optional[bytes] = None,
              headers: Optional[Dict[str, str]] = None) -> Tuple[int, Any, Any]:
        resp = self._open(method, path, body, headers)
        try:
            data = resp.read()
        except (OSError, http.client.HTTPException) as e:
            raise ServerUnreachable(f"connection to {self.url} broke: {e!r}") from None
        finally:
            resp.close()
        status = resp.status if hasattr(resp, "status") else resp.code
        if status == 304 or not data:
            return status, None, resp.headers
        try:
            return status, json.loads(data.decode("utf-8")), resp.headers
        except ValueError:
            raise HbakeError(f"{method} {path}: the answer is not JSON", status) from None

    def _submission(self, height: ImageInput, spec: Dict[str, Any],
                    albedo: Optional[ImageInput]) -> Tuple[bytes, str]:
        if not isinstance(spec, dict):
            raise HbakeError("spec must be a dict (the bake spec, docs/api.md)", field="spec")
        content, name = _read_image(height, "height")
        parts = [("spec", None, "application/json", normalised_spec(spec).encode("utf-8")),
                 ("height", name, "application/octet-stream", content)]
        if albedo is not None:
            a, a_name = _read_image(albedo, "albedo")
            parts.append(("albedo", a_name, "application/octet-stream", a))
        return _multipart(parts)

    # ---- the API -----------------------------------------------------------------------------

    def submit(self, height: ImageInput, spec: Dict[str, Any],
               idempotency_key: Optional[str] = None,
               albedo: Optional[ImageInput] = None) -> "Job":
        """POST /v1/jobs: queue a bake of `height` (a path or the file's bytes) with `spec`.
        `albedo`: the image part of a spec with ``scene.interreflection.albedo: "map"``. The same
        idempotency_key with the same body returns the first job instead of a new one."""
        body, content_type = self._submission(height, spec, albedo)
        headers = {"Content-Type": content_type}
        if idempotency_key:
            headers["Idempotency-Key"] = idempotency_key
        _, data, _ = self._json(*_route("submit"), body, headers)
        return Job(self, data)

    def plan(self, height: ImageInput, spec: Dict[str, Any],
             albedo: Optional[ImageInput] = None) -> Dict[str, Any]:
        """POST /v1/plans: what the bake would run and why, with its estimated cost; nothing is
        baked. ``{"effects": [...], "stages": [{"name", "runs", "reason", "seconds", "bytes"}],
        "seconds", "bytes"}``."""
        body, content_type = self._submission(height, spec, albedo)
        _, data, _ = self._json(*_route("plan"), body, {"Content-Type": content_type})
        return data

    def job(self, job_id: str) -> "Job":
        """GET /v1/jobs/{id}."""
        _, data, headers = self._json(*_route("job", id=job_id))
        job = Job(self, data)
        job._etag = headers.get("ETag")
        return job

    def jobs(self, state: Optional[str] = None, limit: Optional[int] = None) -> List["Job"]:
        """GET /v1/jobs, newest first, every page (or the first `limit` jobs)."""
        out: List[Job] = []
        token: Optional[str] = None
        while True:
            query = {"limit": str(min(500, limit - len(out)) if limit else 500)}
            if state:
                query["state"] = state
            if token:
                query["page_token"] = token
            method, path = _route("jobs")
            _, data, _ = self._json(method, path + "?" + urllib.parse.urlencode(query))
            out.extend(Job(self, j) for j in data.get("jobs", []))
            token = data.get("next_page_token")
            if not token or (limit and len(out) >= limit):
                return out[:limit] if limit else out

    def devices(self) -> List[Dict[str, Any]]:
        """GET /v1/devices: ``[{"id", "name", "kind", "state", "job"}]``."""
        return self._json(*_route("devices"))[1].get("devices", [])

    def openapi(self) -> Dict[str, Any]:
        """GET /v1/openapi.json: the API this daemon serves."""
        return self._json(*_route("openapi"))[1]

    def submit_many(self, heights: Iterable[ImageInput], spec: Dict[str, Any],
                    out_dir: Union[str, "os.PathLike[str]"], jobs: int = 4,
                    on_update: Optional[Callable[["BatchItem"], None]] = None,
                    maps: Optional[Sequence[str]] = None,
                    timeout: Optional[float] = None) -> List["BatchItem"]:
        """Bakes many height maps with one spec: each to ``out_dir/<name>/``, `jobs` at a time.

        Resumable: each item's Idempotency-Key is batch_key(file bytes, spec), so running the
        same batch again after an interruption gets back the jobs the daemon already has (no
        second bake) and submits only the rest; an item whose folder already holds its maps with
        the recorded SHA-256s (``hbake-batch.json``) is not even asked for. Returns one
        BatchItem per input, in input order; never raises for one item's failure (its
        ``error``)."""
        if jobs < 1:
            raise HbakeError("jobs must be at least 1", field="jobs")
        out = Path(os.fspath(out_dir))
        sources = list(heights)
        items = [BatchItem(Path(os.fspath(h)) if not isinstance(h, (bytes, bytearray)) else None,
                           name) for h, name in _batch_names(sources)]
        lock = threading.Lock()

        def report(item: "BatchItem") -> None:
            if on_update:
                with lock:
                    on_update(item)

        def run(index: int) -> None:
            item = items[index]
            start = time.monotonic()
            try:
                content, _ = _read_image(sources[index], item.name)
                key = batch_key(content, spec)
                folder = out / item.name
                if _batch_done(folder, key):
                    item.state, item.cached = "succeeded", True
                    item.files = sorted(p for p in folder.iterdir()
                                        if p.is_file() and p.name != _BATCH_RECORD)
                    return
                height = content if item.path is None else item.path
                job = _submit_with_retry(self, height, spec, key)
                # The key finds an earlier run's job in any state: one that failed or was
                # canceled is removed and baked again (the batch is re-run to get its maps).
                if job.state in ("failed", "canceled"):
                    job.purge()
                    job = _submit_with_retry(self, height, spec, key)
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


_BATCH_RECORD = "hbake-batch.json"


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


def _safe_file_name(name: str) -> str:
    """An output file name from the server, as a name inside the download folder only."""
    if name in ("", ".", "..") or "/" in name or "\\" in name or "\x00" in name:
        raise HbakeError(f"the server named an output file {name!r}", 0, "protocol")
    return name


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


def _sha256_file(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(_CHUNK), b""):
            digest.update(block)
    return digest.hexdigest()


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


def _write_atomically(path: Path, write: Callable[[Any], None]) -> None:
    """write(f) fills a temporary file beside `path`, which is fsynced and renamed over `path`
    only when write returns; if it raises, the temporary file is removed and `path` untouched."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".part")
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def _atomic_write(path: Path, data: bytes) -> None:
    _write_atomically(path, lambda f: f.write(data))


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


class Job:
    """A job resource (docs/api.md "Jobs"). `data` is the daemon's JSON as last seen."""

    def __init__(self, client: Client, data: Dict[str, Any]):
        self.client = client
        self.data = data
        self._etag: Optional[str] = None

    def __repr__(self) -> str:
        return f"<hbake.Job {self.id} {self.state} {self.fraction:.0%}>"

    @property
    def id(self) -> str:
        return self.data["id"]

    @property
    def state(self) -> str:
        return self.data.get("state", "")

    @property
    def done(self) -> bool:
        return self.state in FINAL_STATES

    @property
    def progress(self) -> Dict[str, Any]:
        return self.data.get("progress") or {}

    @property
    def fraction(self) -> float:
        return float(self.progress.get("fraction") or 0.0)

    @property
    def stage(self) -> str:
        return self.progress.get("stage") or ""

    @property
    def eta_seconds(self) -> Optional[float]:
        return self.progress.get("eta_seconds")

    @property
    def outputs(self) -> List[Dict[str, Any]]:
        return self.data.get("outputs") or []

    @property
    def error(self) -> Optional[Dict[str, Any]]:
        return self.data.get("error")

    @property
    def plan(self) -> Optional[Dict[str, Any]]:
        return self.data.get("plan")

    def refresh(self) -> bool:
        """Re-reads the job (If-None-Match: the daemon answers 304 when nothing changed).
        Returns whether it changed."""
        headers = {"If-None-Match": self._etag} if self._etag else {}
        status, data, resp_headers = self.client._json(*_route("job", id=self.id),
                                                       headers=headers)
        if status == 304:
            return False
        self.data = data
        self._etag = resp_headers.get("ETag")
        return True

    def cancel(self) -> "Job":
        """DELETE /v1/jobs/{id}: a queued job at once, a running one within a chunk. Canceling a
        job that already finished raises HbakeError with status 409."""
        self.data = self.client._json(*_route("cancel", id=self.id))[1]
        return self

    def purge(self) -> None:
        """DELETE /v1/jobs/{id}?purge=true: the job's record, upload and maps removed (a running
        job is refused with 409: cancel it first)."""
        method, path = _route("cancel", id=self.id)
        try:
            self.client._json(method, path + "?purge=true")
        except HbakeError as e:
            if e.status != 404:
                raise

    def events(self, timeout: Optional[float] = None) -> Iterator[Tuple[str, Dict[str, Any]]]:
        """GET /v1/jobs/{id}/events: (event, data) pairs — ``("state", {"id", "state"})`` and
        ``("progress", {"fraction", "stage", "eta_seconds"})`` — until the job's final state.
        `timeout`: seconds without a byte (the daemon sends a keepalive every second)."""
        return self._events(timeout, None)

    def _events(self, timeout: Optional[float],
                deadline: Optional[float]) -> Iterator[Tuple[str, Dict[str, Any]]]:
        """events(), raising TimeoutError once time.monotonic() passes `deadline` (checked on
        every line, keepalives included)."""
        resp = self.client._open(*_route("events", id=self.id),
                                 headers={"Accept": "text/event-stream"},
                                 timeout=timeout or self.client.timeout)
        try:
            event, data_lines = "message", []
            while True:
                try:
                    raw = resp.readline()
                except (OSError, http.client.HTTPException) as e:
                    raise ServerUnreachable(f"event stream broke: {e!r}") from None
                if not raw:
                    return
                if deadline is not None and time.monotonic() > deadline:
                    raise TimeoutError(f"job {self.id} not finished in time")
                line = raw.decode("utf-8", "replace").rstrip("\r\n")
                if not line:
                    if data_lines:
                        try:
                            payload = json.loads("\n".join(data_lines))
                        except ValueError:
                            payload = {"raw": "\n".join(data_lines)}
                        yield event, payload
                    event, data_lines = "message", []
                elif line.startswith(":"):
                    continue
                elif line.startswith("event:"):
                    event = line[6:].strip()
                elif line.startswith("data:"):
                    data_lines.append(line[5:].lstrip(" "))
        finally:
            resp.close()

    def wait(self, on_progress: Optional[Callable[["Job"], None]] = None,
             timeout: Optional[float] = None, poll_interval: float = 0.5,
             unreachable_timeout: float = 60.0) -> "Job":
        """Follows the job to its final state and returns it (with its outputs or error; a
        failed job does not raise). on_progress(job) is called on every change of state or
        progress. Follows the event stream, and polls (If-None-Match) when the stream is refused
        (too many streams) or breaks. `timeout`: seconds, then TimeoutError; a daemon
        unreachable for `unreachable_timeout` seconds in a row: ServerUnreachable."""
        deadline = None if timeout is None else time.monotonic() + timeout

        def left() -> Optional[float]:
            if deadline is None:
                return None
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise TimeoutError(f"job {self.id} not finished after {timeout} s")
            return remaining

        def notify() -> None:
            if on_progress:
                on_progress(self)

        if not self.done:
            try:
                stream_timeout = min(10.0, left() or 10.0)
                for event, data in self._events(stream_timeout, deadline):
                    if event == "progress":
                        progress = dict(self.progress)
                        progress.update(data)
                        self.data["progress"] = progress
                        self.data["state"] = "running"
                        notify()
                    elif event == "state":
                        if data.get("state") in FINAL_STATES:
                            break
                        self.data["state"] = data.get("state", self.state)
                        notify()
                    left()
            except HbakeError as e:
                if isinstance(e, ServerUnreachable) or e.status in (429, 503):
                    pass  # poll instead
                else:
                    raise
        # The final record (outputs, error), or polling until there is one.
        lost_since = None
        while True:
            try:
                if self.refresh():
                    notify()
                lost_since = None
            except ServerUnreachable:
                lost_since = lost_since or time.monotonic()
                if time.monotonic() - lost_since > unreachable_timeout:
                    raise
            if self.done:
                return self
            remaining = left()
            time.sleep(poll_interval if remaining is None else min(poll_interval, remaining))

    def download(self, directory: Union[str, "os.PathLike[str]"],
                 maps: Optional[Sequence[str]] = None,
                 format: Optional[str] = None) -> List[Path]:
        """Writes the job's maps into `directory` (created) and returns their paths. Each file is
        written to a temporary name and renamed when complete, so a reader never sees half a
        map; the stored files are checked against the SHA-256 the job lists. maps: the map names
        to fetch (default all); format: None for the files as baked, or ``exr``, ``png``,
        ``tif`` for conversions (docs/api.md)."""
        if self.state != "succeeded":
            self.refresh()
        if self.state != "succeeded":
            raise JobNotSucceeded(f"job {self.id} is {self.state}: it has no maps", 409,
                                  "conflict")
        if format not in (None, "exr", "png", "tif"):
            raise HbakeError(f"format must be exr, png or tif, not '{format}'", field="format")
        wanted = set(maps) if maps is not None else None
        if wanted is not None:
            unknown = wanted - {o["map"] for o in self.outputs}
            if unknown:
                raise HbakeError(f"job {self.id} has no map {', '.join(sorted(unknown))}",
                                 404, "not_found", "maps")
        folder = Path(os.fspath(directory))
        folder.mkdir(parents=True, exist_ok=True)
        paths = []
        for o in self.outputs:
            if wanted is not None and o["map"] not in wanted:
                continue
            name = _safe_file_name(o.get("file", ""))
            url = o["url"]
            check = o.get("sha256")
            if format is not None and not name.endswith("." + format):
                name = f"{o['map']}.{format}"
                url = _route("output", id=self.id, file=name)[1]
                check = None  # a conversion: the listed digest is the stored file's
            paths.append(self._fetch(url, folder / name, check))
        return paths

    def _fetch(self, url: str, target: Path, sha256: Optional[str]) -> Path:
        resp = self.client._open("GET", url, headers={"Accept": "*/*"})

        def write(f) -> None:
            digest, received = hashlib.sha256(), 0
            while True:
                try:
                    block = resp.read(_CHUNK)
                except (OSError, http.client.HTTPException) as e:
                    raise ServerUnreachable(f"download of {url} broke: {e!r}") from None
                if not block:
                    break
                digest.update(block)
                f.write(block)
                received += len(block)
            expected = resp.headers.get("Content-Length")
            if expected is not None and expected.isdigit() and int(expected) != received:
                raise ServerUnreachable(f"download of {url} ended after {received} of {expected} "
                                        "bytes")
            if sha256 and digest.hexdigest() != sha256:
                raise HbakeError(f"{url}: SHA-256 {digest.hexdigest()} is not the listed "
                                 f"{sha256}", 0, "checksum_mismatch")

        try:
            _write_atomically(target, write)
            return target
        finally:
            resp.close()
