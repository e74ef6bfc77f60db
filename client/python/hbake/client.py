"""The hbake HTTP API (docs/api.md) as Python objects: Client, Job, batch submission.

Standard library only (urllib, json, hashlib, threading), so the module loads inside the Python
that Blender, Houdini, Maya, Nuke or Substance bundle (3.9 or newer).

Client is here; the rest lives beside it in the package (transport: routes, request bodies and
error answers; job: Job; batch: submit_many's items and records; files: atomic writes) and every
name this module had is still importable from it.
"""
import http.client
import json
import os
import socket
import ssl
import urllib.error
import urllib.parse
import urllib.request
from typing import Any, Callable, Dict, Iterable, List, Optional, Sequence, Tuple, Union

from .batch import (_BATCH_RECORD, BatchItem, _batch_done, _batch_names,  # noqa: F401
                    _batch_record, _submit_with_retry, batch_key, run_batch)
from .errors import HbakeError, JobNotSucceeded, ServerUnreachable  # noqa: F401
from .files import (_CHUNK, _atomic_write, _safe_file_name, _sha256_file,  # noqa: F401
                    _write_atomically)
from .job import FINAL_STATES, Job  # noqa: F401
from .transport import (ROUTES, ImageInput, _error_from, _multipart, _read_image,  # noqa: F401
                        _route, normalised_spec)
from .types import Device, Plan, PlanEffect, PlanStage  # noqa: F401


class Client:
    """A connection to one hbake daemon (``hbaked serve``, docs/api.md).

    url: ``http://host:port`` or ``https://host:port`` (default ``$HBAKE_SERVER``, else
    ``http://127.0.0.1:8080``); token: the bearer token of an ``--auth token`` daemon (default
    ``$HBAKE_TOKEN``); ca_cert: a PEM file of a private CA for https (default
    ``$HBAKE_CA_CERT``); timeout: seconds for one request (uploads and downloads: per socket
    operation).

    Calls:
        submit(height, spec) -> Job          queue a bake (POST /v1/jobs)
        plan(height, spec) -> Plan           what a bake would run and cost (POST /v1/plans)
        job(id) -> Job, jobs() -> [Job]      read jobs (GET /v1/jobs[/{id}])
        devices() -> [Device]                the daemon's devices (GET /v1/devices)
        submit_many(heights, spec, out_dir)  a resumable batch -> [BatchItem]
        openapi() -> dict                    the API description

    Errors: every refusal raises HbakeError with the daemon's ``status``, ``code`` and
    ``field``; no answer at all raises ServerUnreachable (a subclass).
    """

    def __init__(self, url: Optional[str] = None, token: Optional[str] = None,
                 timeout: float = 30.0, ca_cert: Optional[str] = None):
        """Checks the URL (HbakeError with field ``url`` unless it is http(s)://host[:port]);
        nothing is sent until the first call."""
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
                    albedo: Optional[ImageInput],
                    notify: Optional[str] = None) -> Tuple[bytes, str]:
        if not isinstance(spec, dict):
            raise HbakeError("spec must be a dict (the bake spec, docs/api.md)", field="spec")
        content, name = _read_image(height, "height")
        parts = [("spec", None, "application/json", normalised_spec(spec).encode("utf-8")),
                 ("height", name, "application/octet-stream", content)]
        if albedo is not None:
            a, a_name = _read_image(albedo, "albedo")
            parts.append(("albedo", a_name, "application/octet-stream", a))
        if notify:
            parts.append(("notify", None, "text/plain", notify.encode("utf-8")))
        return _multipart(parts)

    # ---- the API -----------------------------------------------------------------------------

    def submit(self, height: ImageInput, spec: Dict[str, Any],
               idempotency_key: Optional[str] = None,
               albedo: Optional[ImageInput] = None,
               notify: Optional[str] = None) -> "Job":
        """Queues a bake (POST /v1/jobs) and returns its Job, usually ``queued``.

        height: the height map, a path or the file's bytes (PNG, TIFF, EXR, ...); spec: the
        bake spec as a dict (docs/api.md; ``{}`` takes every default); idempotency_key: the
        same key with the same body returns the first job instead of a new one (with another
        body: HbakeError 422 ``idempotency_mismatch``); albedo: the albedo image of a spec with
        ``scene.interreflection.albedo: "map"``; notify: a URL the daemon POSTs the job to,
        signed, when it ends (docs/api.md "Notifications"; its host must be in the daemon's
        ``--notify-allow``, else HbakeError 422, field ``notify``).

        Raises HbakeError for a refused spec or image (422 naming the ``field``, 413, 415) or a
        full queue (429, ``retry_after`` set)."""
        return self._submit(height, spec, idempotency_key, albedo, notify)[0]

    def _submit(self, height: ImageInput, spec: Dict[str, Any], idempotency_key: Optional[str],
                albedo: Optional[ImageInput], notify: Optional[str] = None) -> Tuple["Job", bool]:
        """submit(), and whether the daemon answered with the job it already had for the key
        (200) rather than a new one (202)."""
        body, content_type = self._submission(height, spec, albedo, notify)
        headers = {"Content-Type": content_type}
        if idempotency_key:
            headers["Idempotency-Key"] = idempotency_key
        status, data, _ = self._json(*_route("submit"), body, headers)
        return Job(self, data), status == 200

    def plan(self, height: ImageInput, spec: Dict[str, Any],
             albedo: Optional[ImageInput] = None) -> Plan:
        """What a bake of `height` with `spec` would run and why, with its estimated cost
        (POST /v1/plans); nothing is baked or stored. The arguments are submit()'s; so are
        the errors."""
        body, content_type = self._submission(height, spec, albedo)
        _, data, _ = self._json(*_route("plan"), body, {"Content-Type": content_type})
        return Plan.from_json(data)

    def job(self, job_id: str) -> "Job":
        """The job with this id (GET /v1/jobs/{id}); HbakeError 404 when there is none (or it
        belongs to another tenant)."""
        _, data, headers = self._json(*_route("job", id=job_id))
        job = Job(self, data)
        job._etag = headers.get("ETag")
        return job

    def jobs(self, state: Optional[str] = None, limit: Optional[int] = None) -> List["Job"]:
        """Jobs, newest first (GET /v1/jobs, every page): all of them, or the first `limit`;
        state: only jobs in that state (``queued``, ``running``, ``succeeded``, ``failed``,
        ``canceled``)."""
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

    def devices(self) -> List[Device]:
        """The devices that can run bakes (GET /v1/devices): this daemon's, then those of the
        daemons sharing its job store, each idle, busy (with its job) or starting."""
        return [Device.from_json(d) for d in self._json(*_route("devices"))[1].get("devices", [])]

    def openapi(self) -> Dict[str, Any]:
        """The API this daemon serves (GET /v1/openapi.json), as a dict."""
        return self._json(*_route("openapi"))[1]

    def submit_many(self, heights: Iterable[ImageInput], spec: Dict[str, Any],
                    out_dir: Union[str, "os.PathLike[str]"], jobs: int = 4,
                    on_update: Optional[Callable[["BatchItem"], None]] = None,
                    maps: Optional[Sequence[str]] = None,
                    timeout: Optional[float] = None,
                    notify: Optional[str] = None) -> List["BatchItem"]:
        """Bakes many height maps with one spec: each to ``out_dir/<name>/`` (the file's stem,
        made unique; with its ``job.json`` and ``hbake-batch.json``), `jobs` at a time, as
        ``hbake submit DIR --out OUT`` does.

        Resumable: each item's Idempotency-Key is batch_key(file bytes, spec), so running the
        same batch again after an interruption gets back the jobs the daemon already has (no
        second bake: ``obtained == "reattached"``) and submits only the rest; an item whose
        folder already holds its maps with the recorded SHA-256s (``hbake-batch.json``) is not
        even asked for (``skipped``); an item whose earlier job failed or was canceled has it
        purged and is baked again. 429 and 503 answers are retried as Retry-After says.

        heights: paths or bytes; maps: the map names to download (default all); timeout:
        seconds to wait for each job; notify: each job's notify URL (submit()); on_update(item):
        called, one call at a time, on every
        change of an item in flight, and once more with its final state (the last call for
        that item). Returns one BatchItem per input, in input order; never raises for one
        item's failure (its ``error``)."""
        return run_batch(self, heights, spec, out_dir, jobs, on_update, maps, timeout, notify)
