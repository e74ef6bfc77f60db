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
from .files import _CHUNK, _atomic_write, _safe_file_name, _write_atomically
from .transport import _route
from .types import Plan

if TYPE_CHECKING:
    from .client import Client

FINAL_STATES = ("succeeded", "failed", "canceled")

# The job as the daemon reported it, beside its maps (the C++ client's fetch writes the same).
JOB_RECORD = "job.json"


def job_json_text(job: Dict[str, Any]) -> str:
    """The text of ``job.json``: the job's JSON with sorted keys, indented by 2, UTF-8 as is,
    and a newline: the bytes ``hbake fetch`` writes (nlohmann's dump(2))."""
    return json.dumps(job, indent=2, sort_keys=True, ensure_ascii=False) + "\n"


class Job:
    """A bake job on the daemon (docs/api.md "Jobs"), as Client.submit, Client.job and
    Client.jobs return it.

    A job goes ``queued`` -> ``running`` -> ``succeeded`` | ``failed`` | ``canceled``. The
    properties read ``data``, the daemon's JSON as last seen: refresh() re-reads it, wait()
    follows it to its end, cancel() stops it, download() fetches its maps, purge() removes it.
    """

    def __init__(self, client: "Client", data: Dict[str, Any]):
        self.client = client
        self.data = data
        self._etag: Optional[str] = None

    def __repr__(self) -> str:
        return f"<hbake.Job {self.id} {self.state} {self.fraction:.0%}>"

    @property
    def id(self) -> str:
        """The job's id (16 hex digits), as the routes and ``hbake status ID`` take it."""
        return self.data["id"]

    @property
    def state(self) -> str:
        """``queued``, ``running``, ``succeeded``, ``failed`` or ``canceled``."""
        return self.data.get("state", "")

    @property
    def done(self) -> bool:
        """Whether the job is in a final state (succeeded, failed or canceled)."""
        return self.state in FINAL_STATES

    @property
    def progress(self) -> Dict[str, Any]:
        """The daemon's progress object: ``{"fraction", "stage", "eta_seconds"}`` (read the
        properties of the same names instead)."""
        return self.data.get("progress") or {}

    @property
    def fraction(self) -> float:
        """How far the bake is, 0.0 to 1.0 (1.0 once succeeded)."""
        return float(self.progress.get("fraction") or 0.0)

    @property
    def stage(self) -> str:
        """What the job is doing: the bake's stage (``upload``, ``horizon_integrate``, ...;
        ``done`` once succeeded; a failed or canceled job keeps the stage it stopped in), or,
        before the bake reports a stage, the job's state (``queued``, ``running``). Never
        empty."""
        return self.progress.get("stage") or self.state

    @property
    def eta_seconds(self) -> Optional[float]:
        """Seconds the bake still needs, estimated; None until it has made measurable
        progress."""
        return self.progress.get("eta_seconds")

    @property
    def outputs(self) -> List[Dict[str, Any]]:
        """A succeeded job's maps: ``[{"map", "file", "bytes", "sha256", "url"}]``; empty for
        any other state (download() fetches them)."""
        return self.data.get("outputs") or []

    @property
    def error(self) -> Optional[Dict[str, Any]]:
        """Why a failed job failed, ``{"code", "message", "field"}`` (docs/api.md "Errors");
        None otherwise."""
        return self.data.get("error")

    @property
    def warnings(self) -> List[str]:
        """What makes the job doubtful although the daemon accepted it, as sentences: an input
        smaller than 4 x 4 texels or whose heights are all equal, or (a farm) a device kind no
        live worker has now. Empty when nothing (docs/api.md "Jobs")."""
        return list(self.data.get("warnings") or [])

    @property
    def notify(self) -> Optional[str]:
        """The URL the daemon tells when the job ends (submit's ``notify``), or None."""
        return self.data.get("notify")

    @property
    def plan(self) -> Optional[Plan]:
        """The plan the job was made with (as Client.plan returns it), or None for a job the
        daemon has no plan for (stored before plans existed)."""
        plan = self.data.get("plan")
        return Plan.from_json(plan) if plan else None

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

    def cancel(self, timeout: Optional[float] = 30.0, poll_interval: float = 0.2) -> "Job":
        """Cancels the job (DELETE /v1/jobs/{id}) and returns it once the cancel took effect:
        in a final state, normally ``canceled`` (or ``succeeded``/``failed`` when the bake ended
        first). A queued job is canceled at once; a running one stops within a chunk of the
        bake (on another daemon of a farm, within a second and a chunk), so until the daemon
        says it stopped this re-reads the job every `poll_interval` seconds.

        Raises HbakeError with status 409 (code ``conflict``) when the job had already finished
        before the cancel, and TimeoutError when it is still not final after `timeout` seconds
        (None: wait as long as it takes); the daemon keeps the cancel request either way."""
        self.data = self.client._json(*_route("cancel", id=self.id))[1]
        self._etag = None
        deadline = None if timeout is None else time.monotonic() + timeout
        while not self.done:
            if deadline is not None and time.monotonic() >= deadline:
                raise TimeoutError(f"job {self.id} is still {self.state} {timeout} s after its "
                                   "cancel")
            time.sleep(poll_interval)
            self.refresh()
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
        """Writes the job's maps into `directory` (created), then ``job.json`` beside them (the
        job as the daemon reports it, as ``hbake fetch`` writes it), and returns the maps'
        paths (not job.json's). Each file is written to a temporary name and renamed when
        complete, so a reader never sees half a map; the stored files are checked against the
        SHA-256 the job lists. maps: the map names to fetch (default all); format: None for the
        files as baked, or ``exr``, ``png``, ``tif`` for conversions (docs/api.md).

        Raises JobNotSucceeded for a job that did not succeed, HbakeError (404, field ``maps``)
        for a map the job does not have, and HbakeError (code ``checksum_mismatch``) for a file
        that does not match its SHA-256."""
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
        _atomic_write(folder / JOB_RECORD, job_json_text(self.data).encode("utf-8"))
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
