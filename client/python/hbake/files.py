"""The client's files on disk: maps and batch records written atomically, their SHA-256, and the
server's output names checked before they become paths."""
import hashlib
import os
import tempfile
from pathlib import Path
from typing import Any, Callable

from .errors import HbakeError

_CHUNK = 1 << 16


def _safe_file_name(name: str) -> str:
    """An output file name from the server, as a name inside the download folder only."""
    if name in ("", ".", "..") or "/" in name or "\\" in name or "\x00" in name:
        raise HbakeError(f"the server named an output file {name!r}", 0, "protocol")
    return name


def _sha256_file(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(_CHUNK), b""):
            digest.update(block)
    return digest.hexdigest()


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
