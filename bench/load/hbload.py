"""Shared pieces of the hbake load and fault tools (bench/load/).

Deterministic height maps (16-bit PNG, written here with zlib), the job catalogue (inputs x
specs x priorities), expected output hashes from one-shot bakes (`hbaked bake`, cached on disk per
(input, spec)), a small daemon controller for loopback runs, RSS sampling and an HTTP helper that
knows about bearer tokens and HTTPS.

Python 3.11 standard library + numpy + requests (Debian: python3-numpy, python3-requests).
"""
from __future__ import annotations

import hashlib
import json
import os
import random
import signal
import struct
import subprocess
import sys
import threading
import time
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
DEFAULT_HBAKED = REPO / "build" / "release" / "server" / "hbaked"
FINAL_STATES = ("succeeded", "failed", "canceled")


# ----------------------------------------------------------------------------------------------
# Height maps


def _png_chunk(kind: bytes, data: bytes) -> bytes:
    body = kind + data
    return struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body) & 0xFFFFFFFF)


def png16_gray(values: np.ndarray) -> bytes:
    """A 16-bit greyscale PNG of `values` (2-D, in [0, 1])."""
    h, w = values.shape
    q = np.clip(np.rint(values * 65535.0), 0, 65535).astype(">u2")
    rows = np.zeros((h, 1 + 2 * w), dtype=np.uint8)  # filter byte 0 (None) per row
    rows[:, 1:] = q.view(np.uint8).reshape(h, 2 * w)
    ihdr = struct.pack(">IIBBBBB", w, h, 16, 0, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + _png_chunk(b"IHDR", ihdr) +
            _png_chunk(b"IDAT", zlib.compress(rows.tobytes(), 6)) + _png_chunk(b"IEND", b""))


def height_map(size: int, seed: int) -> np.ndarray:
    """A tileable bumpy surface: a few random sinusoids plus seeded noise, values in [0, 1]."""
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:size, 0:size].astype(np.float64) / size
    h = np.zeros((size, size))
    for _ in range(6):
        fx, fy = rng.integers(1, 9, size=2)
        phase = rng.uniform(0, 2 * np.pi)
        h += rng.uniform(0.2, 1.0) * np.sin(2 * np.pi * (fx * x + fy * y) + phase)
    h += 0.15 * rng.standard_normal((size, size))
    h -= h.min()
    return h / max(h.max(), 1e-12)


def sha256_hex(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


# ----------------------------------------------------------------------------------------------
# Map files compared but for their job id: a service job writes its id into every file (EXR
# attribute or PNG text chunk hbake:job) and a one-shot bake writes none, so the same bake is the
# same pixels and header but for that one attribute (tests/served_map.hpp does the same in C++).

JOB_ATTRIBUTE = b"hbake:job"
EXR_MAGIC = b"\x76\x2f\x31\x01"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _exr_but_job(data: bytes) -> tuple[bytes, str | None]:
    """The EXR header without hbake:job, the chunk offsets made relative to the first chunk,
    then the chunks; and the job id (None: no such attribute)."""
    kept, job, pos = [data[:8]], None, 8
    while data[pos] != 0:
        name_end = data.index(b"\0", pos)
        type_end = data.index(b"\0", name_end + 1)
        (size,) = struct.unpack_from("<i", data, type_end + 1)
        end = type_end + 5 + size
        if data[pos:name_end] == JOB_ATTRIBUTE:
            job = data[type_end + 5:end].decode()
        else:
            kept.append(data[pos:end])
        pos = end
    table = pos + 1
    (first,) = struct.unpack_from("<Q", data, table)
    count, rem = divmod(first - table, 8)
    offsets = struct.unpack_from(f"<{count}Q", data, table) if count > 0 and not rem else ()
    if not offsets or min(offsets) != first or max(offsets) >= len(data):
        raise ValueError("EXR chunk offset table is not where the first chunk says")
    rebased = struct.pack(f"<{count}Q", *(o - first for o in offsets))
    return b"".join(kept) + b"\0" + rebased + data[first:], job


def _png_but_job(data: bytes) -> tuple[bytes, str | None]:
    """The PNG without its hbake:job text chunk, and the job id (None: no such chunk)."""
    kept, job, pos = [PNG_MAGIC], None, 8
    while pos < len(data):
        (length,) = struct.unpack_from(">I", data, pos)
        kind, end = data[pos + 4:pos + 8], pos + 12 + length
        body = data[pos + 8:pos + 8 + length]
        if kind in (b"tEXt", b"iTXt", b"zTXt") and body.split(b"\0", 1)[0] == JOB_ATTRIBUTE:
            value = body.split(b"\0", 1)[1]
            job = value.decode("latin-1") if kind == b"tEXt" else value.decode("latin-1", "replace")
        else:
            kept.append(data[pos:end])
        pos = end
    return b"".join(kept), job


def map_digest(data: bytes) -> tuple[str, str | None]:
    """SHA-256 of a map file but for its hbake:job attribute, and that attribute's value."""
    if data.startswith(EXR_MAGIC):
        rest, job = _exr_but_job(data)
    elif data.startswith(PNG_MAGIC):
        rest, job = _png_but_job(data)
    else:
        raise ValueError("not an EXR or PNG map file")
    return sha256_hex(rest), job


def served_map_problems(fname: str, body: bytes, job_id: str,
                        expected: dict[str, str] | None) -> list[str]:
    """What is wrong with a job's served file: a job id that is not the job's, or (with the
    one-shot bake's digests) other pixels or header."""
    try:
        digest, job = map_digest(body)
    except (ValueError, IndexError, struct.error) as e:
        return [f"{fname}: not a map file ({e})"]
    problems = []
    if job != job_id:
        problems.append(f"{fname}: hbake:job {job!r} != the job's id {job_id}")
    if expected is not None and fname in expected and digest != expected[fname]:
        problems.append(f"{fname}: digest but for hbake:job {digest} != one-shot {expected[fname]}")
    return problems


def canonical(spec: dict) -> str:
    return json.dumps(spec, sort_keys=True, separators=(",", ":"))


# ----------------------------------------------------------------------------------------------
# Job catalogue

# Specs: (name, spec). Cheap ones for tiny maps, heavier for the rest; a variety of maps, quality
# presets, engine presets, borders, pixel types and file formats.
SPECS = {
    "normal": {"outputs": ["normal"]},
    "draft_sn_ao": {"outputs": ["shadowed_normal", "ao"], "quality": "draft"},
    "prod_unreal": {"outputs": ["normal", "shadowed_normal", "ao", "bent_normal"],
                    "quality": "production", "depth": 0.08, "format": {"preset": "unreal"}},
    "draft_clamp_float": {"outputs": ["rnm", "curvature", "ao"], "quality": "draft",
                          "borders": "clamp", "format": {"type": "float", "compression": "piz"}},
    "march_png": {"outputs": ["normal", "horizon"], "quality": "custom",
                  "horizon": {"algorithm": "march", "directions": 8, "steps": 16,
                              "map_azimuths": 4},
                  "format": {"file": "png16"}},
}


@dataclass(frozen=True)
class JobKind:
    name: str
    size: int
    seeds: tuple[int, ...]
    specs: tuple[str, ...]
    weight: int


# The Locust mix: many tiny and small jobs, a few big ones.
LOCUST_KINDS = (
    JobKind("tiny", 32, (1, 2, 3), ("normal", "draft_sn_ao", "draft_clamp_float"), 60),
    JobKind("small", 128, (4, 5), ("draft_sn_ao", "prod_unreal", "march_png"), 25),
    JobKind("medium", 512, (6,), ("draft_sn_ao", "prod_unreal"), 10),
    JobKind("large", 1024, (7,), ("draft_sn_ao",), 4),
    JobKind("huge", 2048, (8,), ("draft_sn_ao",), 1),
)
PRIORITIES = (0, 50, 50, 100)  # each distinct value costs a one-shot bake per input+spec


def with_priority(spec_name: str, priority: int) -> dict:
    return dict(SPECS[spec_name], priority=priority)


def combos(kinds=LOCUST_KINDS):
    """Every (size, seed, spec) a run over `kinds` can submit: what to one-shot beforehand."""
    for k in kinds:
        for seed in k.seeds:
            for s in k.specs:
                for p in sorted(set(PRIORITIES)):
                    yield k.size, seed, with_priority(s, p)


def input_name(size: int, seed: int) -> str:
    return f"h{size}_s{seed}.png"


EXPECTED_DIR = "expected-but-job"


@dataclass
class Expected:
    """The one-shot bake's files for one (input, spec): file name -> map_digest."""
    files: dict[str, str]
    seconds: float


class Catalogue:
    """Inputs (PNG bytes) and expected output digests, cached under `cache_dir` (expected/ holds
    map_digest values; the raw-SHA-256 caches of earlier versions lie in a folder it no longer
    reads)."""

    def __init__(self, cache_dir: Path, hbaked: Path | None = None, log=print):
        self.dir = Path(cache_dir)
        (self.dir / "inputs").mkdir(parents=True, exist_ok=True)
        (self.dir / EXPECTED_DIR).mkdir(parents=True, exist_ok=True)
        self.hbaked = Path(hbaked) if hbaked else None
        self.log = log
        self._inputs: dict[str, bytes] = {}
        self._expected: dict[tuple[str, str], Expected] = {}
        self._lock = threading.Lock()

    def input(self, size: int, seed: int) -> tuple[str, bytes]:
        name = input_name(size, seed)
        with self._lock:
            if name not in self._inputs:
                path = self.dir / "inputs" / name
                if not path.exists():
                    tmp = path.with_suffix(".tmp")
                    tmp.write_bytes(png16_gray(height_map(size, seed)))
                    tmp.replace(path)
                self._inputs[name] = path.read_bytes()
            return name, self._inputs[name]

    @staticmethod
    def bake_key(spec: dict) -> dict:
        # The whole spec, priority included: the EXR header carries the normalised spec, so the
        # same bake at priorities 0 and 100 gives different bytes (checked). The input's file
        # name is in the files too (hbake:input), and in the key (expected()).
        return dict(spec)

    def expected(self, name: str, data: bytes, spec: dict) -> Expected:
        key_spec = self.bake_key(spec)
        key = (sha256_hex(data) + name, canonical(key_spec))
        with self._lock:
            if key in self._expected:
                return self._expected[key]
        digest = sha256_hex((key[0] + key[1]).encode())[:24]
        path = self.dir / EXPECTED_DIR / f"{digest}.json"
        if path.exists():
            doc = json.loads(path.read_text())
        else:
            if self.hbaked is None:
                raise RuntimeError("no expected hashes cached and no hbaked binary to bake them")
            doc = self._oneshot(name, data, key_spec, digest)
            path.write_text(json.dumps(doc, indent=1))
        e = Expected(doc["files"], doc["seconds"])
        with self._lock:
            self._expected[key] = e
        return e

    def _oneshot(self, name: str, data: bytes, spec: dict, digest: str) -> dict:
        work = self.dir / "oneshot" / digest
        work.mkdir(parents=True, exist_ok=True)
        (work / name).write_bytes(data)
        (work / "spec.json").write_text(json.dumps(spec))
        out = work / "out"
        t0 = time.monotonic()
        subprocess.run([str(self.hbaked), "bake", str(work / name), "-q", "--spec",
                        str(work / "spec.json"), "--out", str(out)], check=True,
                       env=daemon_env())
        seconds = time.monotonic() - t0
        manifest = json.loads((out / "manifest.json").read_text())
        files = {}
        for o in manifest["outputs"]:
            data = (out / o["file"]).read_bytes()
            if sha256_hex(data) != o["sha256"]:
                raise RuntimeError(f"one-shot manifest disagrees with its own file {o['file']}")
            digest, job = map_digest(data)
            if job is not None:
                raise RuntimeError(f"one-shot file {o['file']} names a job ({job})")
            files[o["file"]] = digest
        self.log(f"one-shot {name} {canonical(spec)}: {len(files)} files, {seconds:.2f} s")
        for p in out.iterdir():
            p.unlink()
        return {"input": name, "spec": spec, "files": files, "seconds": seconds}


# ----------------------------------------------------------------------------------------------
# Daemon control (loopback)


def daemon_env() -> dict:
    env = dict(os.environ)
    env.setdefault("OCL_ICD_FILENAMES", "libpocl.so.2")
    env.setdefault("POCL_MAX_PTHREAD_COUNT", str(os.cpu_count() or 2))
    return env


class Daemon:
    """`hbaked serve --listen 127.0.0.1:0 --data-dir DIR`, restartable on the same data dir."""

    def __init__(self, hbaked: Path, data_dir: Path, log_path: Path, extra: list[str] = ()):
        self.hbaked, self.data_dir, self.log_path = Path(hbaked), Path(data_dir), Path(log_path)
        self.extra = list(extra)
        self.proc: subprocess.Popen | None = None
        self.port = 0
        self.starts = 0

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def start(self, timeout: float = 60.0) -> float:
        """Starts it and waits for /readyz; returns the seconds that took."""
        import requests
        self.data_dir.mkdir(parents=True, exist_ok=True)
        port_file = self.data_dir / "hbaked.port"
        port_file.unlink(missing_ok=True)
        log = open(self.log_path, "ab")
        log.write(f"\n--- start {self.starts} at {time.time():.3f}\n".encode())
        log.flush()
        t0 = time.monotonic()
        self.proc = subprocess.Popen(
            [str(self.hbaked), "serve", "--listen", "127.0.0.1:0", "--data-dir",
             str(self.data_dir), *self.extra], stdout=log, stderr=log, env=daemon_env())
        log.close()
        self.starts += 1
        while True:
            if self.proc.poll() is not None:
                raise RuntimeError(f"hbaked exited with {self.proc.returncode} at start; "
                                   f"see {self.log_path}")
            if time.monotonic() - t0 > timeout:
                raise RuntimeError(f"hbaked not ready after {timeout} s; see {self.log_path}")
            if port_file.exists() and port_file.read_text().strip():
                self.port = int(port_file.read_text().strip())
                try:
                    if requests.get(self.url + "/readyz", timeout=2).status_code == 200:
                        return time.monotonic() - t0
                except requests.RequestException:
                    pass
            time.sleep(0.05)

    def kill9(self) -> None:
        if self.proc and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGKILL)
            self.proc.wait()

    def stop(self, timeout: float = 20.0) -> int | None:
        if not self.proc:
            return None
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        return self.proc.returncode

    def rss_kb(self) -> int | None:
        return rss_kb(self.proc.pid) if self.proc and self.proc.poll() is None else None


def rss_kb(pid: int) -> int | None:
    try:
        for line in open(f"/proc/{pid}/status"):
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    except OSError:
        return None
    return None


class RssSampler(threading.Thread):
    """Samples a pid's VmRSS every `interval` seconds into a list of (t, rss_kb, extra())."""

    def __init__(self, pid_fn, interval=1.0, extra=lambda: None):
        super().__init__(daemon=True)
        self.pid_fn, self.interval, self.extra = pid_fn, interval, extra
        self.samples: list[tuple[float, int, object]] = []
        self._stop = threading.Event()
        self.t0 = time.monotonic()

    def run(self):
        while not self._stop.is_set():
            pid = self.pid_fn()
            kb = rss_kb(pid) if pid else None
            if kb is not None:
                self.samples.append((time.monotonic() - self.t0, kb, self.extra()))
            self._stop.wait(self.interval)

    def stop(self):
        self._stop.set()
        self.join(5)


# ----------------------------------------------------------------------------------------------
# HTTP


def session_for(base_url: str):
    """A requests session with the bearer token (HBAKE_TOKEN) and TLS settings (HBAKE_CA_CERT:
    a CA bundle or certificate to trust; HBAKE_TLS_INSECURE=1 skips verification; HBAKE_CLIENT_CERT
    and HBAKE_CLIENT_KEY for client certificates) applied."""
    import requests
    s = requests.Session()
    apply_auth(s)
    return s


def apply_auth(s) -> None:
    token = os.environ.get("HBAKE_TOKEN")
    if token:
        s.headers["Authorization"] = f"Bearer {token}"
    if os.environ.get("HBAKE_CA_CERT"):
        s.verify = os.environ["HBAKE_CA_CERT"]
    if os.environ.get("HBAKE_TLS_INSECURE") == "1":
        s.verify = False
    if os.environ.get("HBAKE_CLIENT_CERT"):
        cert = os.environ["HBAKE_CLIENT_CERT"]
        key = os.environ.get("HBAKE_CLIENT_KEY")
        s.cert = (cert, key) if key else cert


def multipart(spec: dict, name: str, data: bytes) -> dict:
    return {"spec": (None, json.dumps(spec), "application/json"),
            "height": (name, data, "image/png")}


def iter_sse(resp):
    """Yields (event, data) from a text/event-stream response; comments are skipped."""
    event, data = "message", []
    for raw in resp.iter_lines(decode_unicode=False):
        line = raw.decode("utf-8", "replace") if isinstance(raw, bytes) else raw
        if line == "":
            if data:
                yield event, "\n".join(data)
            event, data = "message", []
        elif line.startswith(":"):
            continue
        elif line.startswith("event:"):
            event = line[6:].strip()
        elif line.startswith("data:"):
            data.append(line[5:].lstrip())
    if data:
        yield event, "\n".join(data)


def machine_info() -> dict:
    cpu = "?"
    try:
        cpu = next(l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo")
                   if l.startswith("model name"))
    except (OSError, StopIteration):
        pass
    mem = "?"
    try:
        kb = next(int(l.split()[1]) for l in open("/proc/meminfo") if l.startswith("MemTotal"))
        mem = f"{kb / 2**20:.1f} GiB"
    except (OSError, StopIteration):
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "memory": mem}


def loadavg() -> tuple[float, float, float]:
    a = open("/proc/loadavg").read().split()
    return float(a[0]), float(a[1]), float(a[2])


def percentile(values, p: float):
    if not values:
        return None
    v = sorted(values)
    return v[min(len(v) - 1, int(p * (len(v) - 1) + 0.5))]


if __name__ == "__main__":
    # `python3 hbload.py prepare CACHE_DIR HBAKED`: bake the expected hashes of the Locust mix.
    if len(sys.argv) == 4 and sys.argv[1] == "prepare":
        cat = Catalogue(Path(sys.argv[2]), Path(sys.argv[3]))
        for size, seed, spec in combos():
            name, data = cat.input(size, seed)
            cat.expected(name, data, spec)
        print("prepared", cat.dir)
    else:
        print(__doc__)
        print("usage: hbload.py prepare CACHE_DIR HBAKED")
        sys.exit(2)
