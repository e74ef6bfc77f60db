"""The HTTP API's wire format: the routes this client calls, the request bodies it sends and the
error answers it reads (docs/api.md)."""
import json
import os
import urllib.parse
import uuid
from pathlib import Path
from typing import Any, Dict, Optional, Sequence, Tuple, Union

from .errors import HbakeError

ImageInput = Union[str, "os.PathLike[str]", bytes]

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
