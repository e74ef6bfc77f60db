"""A job resource (docs/api.md "Jobs"): its state and progress, its event stream, waiting for it
and downloading its maps."""
import hashlib
import http.client
import json
import os
import time
from pathlib import Path
from typing import (TYPE_CHECKING, Any, Callable, Dict, Iterator, List, Optional, Sequence, Tuple,
                    Union)

from .errors import HbakeError, JobNotSucceeded, ServerUnreachable
from .files import _CHUNK, _safe_file_name, _write_atomically
from .transport import _route

if TYPE_CHECKING:
    from .client import Client

FINAL_STATES = ("succeeded", "failed", "canceled")


class Job:
    """A job resource (docs/api.md "Jobs"). `data` is the daemon's JSON as last seen."""

    def __init__(self, client: "Client", data: Dict[str, Any]):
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
