"""A real hbaked on loopback for the Python client's tests.

HBAKED names the daemon binary (ctest passes it; default build/release/server/hbaked),
HBAKE_EXAMPLES the bundled examples folder. Each daemon gets its own data dir and an ephemeral
port (hbaked writes it to DATA/hbaked.port); it is stopped with SIGTERM, then SIGKILL.
"""
import os
import signal
import struct
import subprocess
import sys
import time
import zlib
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[2]
sys.path.insert(0, str(HERE.parent))

from daemon import EXAMPLES, HBAKED, Daemon  # noqa: E402,F401  (re-exported for the tests)

# The C++ client, for the tests that compare with it or run its batch (ctest passes it).
HBAKE = os.environ.get("HBAKE_CLIENT", str(REPO / "build" / "release" / "client" / "hbake"))


@pytest.fixture(scope="session")
def daemon(tmp_path_factory):
    d = Daemon(tmp_path_factory.mktemp("daemon") / "data")
    d.data_dir.mkdir()
    d.start()
    yield d
    d.stop()


@pytest.fixture
def make_daemon(tmp_path):
    started = []

    def make(*extra: str) -> Daemon:
        data = tmp_path / f"data{len(started)}"
        data.mkdir()
        d = Daemon(data, *extra).start()
        started.append(d)
        return d

    yield make
    for d in started:
        d.stop()


def bumps(seed: int, size: int = 64) -> bytes:
    """A small tileable height map, different for each seed."""
    import math
    return png16(size, size, lambda x, y: 0.5 + 0.25 * math.sin(2 * math.pi * x * (seed % 3 + 1)
                                                                / size)
                 * math.cos(2 * math.pi * (y + seed) / size))


def write_maps(folder: Path, prefix: str, count: int, seed: int, size: int = 96) -> list:
    """count maps FOLDER/<prefix>NN.png; returns their names (stems), sorted."""
    folder.mkdir(parents=True, exist_ok=True)
    names = [f"{prefix}{i:02d}" for i in range(count)]
    for i, n in enumerate(names):
        (folder / f"{n}.png").write_bytes(bumps(seed + i, size))
    return names


def kill_when_some_finished(proc: subprocess.Popen, out: Path, at_least: int = 3,
                            timeout: float = 240) -> set:
    """SIGKILLs a batch client once `at_least` of its items left their record in OUT/<name>/;
    returns the names of the items finished by then."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and len(list(out.glob("*/hbake-batch.json"))) < at_least:
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    return {p.parent.name for p in out.glob("*/hbake-batch.json")}


def png16(width: int, height: int, value) -> bytes:
    """A 16-bit grayscale PNG of value(x, y) in [0, 1] (standard library only)."""
    rows = bytearray()
    for y in range(height):
        rows.append(0)  # filter: none
        for x in range(width):
            rows += struct.pack(">H", max(0, min(65535, round(value(x, y) * 65535))))

    def chunk(kind: bytes, data: bytes) -> bytes:
        return (struct.pack(">I", len(data)) + kind + data
                + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF))

    return (b"\x89PNG\r\n\x1a\n"
            + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 16, 0, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(bytes(rows)))
            + chunk(b"IEND", b""))
