"""A real hbaked on loopback, for the Python client's tests and the Blender add-on's test (which
runs inside Blender's Python, without pytest).

HBAKED names the daemon binary (default build/release/server/hbaked), HBAKE_EXAMPLES the bundled
examples folder. Each daemon gets its own data dir and an ephemeral port (hbaked writes it to
DATA/hbaked.port); stop() sends SIGTERM, then SIGKILL.
"""
import os
import signal
import subprocess
import time
import urllib.request
from pathlib import Path

REPO = Path(__file__).resolve().parents[3]
HBAKED = os.environ.get("HBAKED", str(REPO / "build" / "release" / "server" / "hbaked"))
EXAMPLES = Path(os.environ.get("HBAKE_EXAMPLES", str(REPO / "examples")))


class Daemon:
    def __init__(self, data_dir: Path, *extra: str):
        self.data_dir = data_dir
        self.extra = list(extra)
        self.proc = None
        self.port = 0

    def start(self, ready_timeout: float = 180.0) -> "Daemon":
        port_file = self.data_dir / "hbaked.port"
        if port_file.exists():
            port_file.unlink()
        self.log = open(self.data_dir.parent / f"{self.data_dir.name}.log", "ab")
        self.proc = subprocess.Popen(
            [os.environ.get("HBAKED", HBAKED), "serve", "--listen", "127.0.0.1:0", "--data-dir", str(self.data_dir)]
            + self.extra, stdout=self.log, stderr=subprocess.STDOUT)
        deadline = time.monotonic() + ready_timeout
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"hbaked exited with {self.proc.returncode}")
            try:
                self.port = int(port_file.read_text().strip())
                break
            except (OSError, ValueError):
                time.sleep(0.02)
        # Ready: devices up and kernels built (/readyz 200).
        while time.monotonic() < deadline:
            try:
                with urllib.request.urlopen(f"{self.url}/readyz", timeout=2) as r:
                    if r.status == 200:
                        return self
            except OSError:
                pass
            time.sleep(0.1)
        raise RuntimeError("hbaked did not become ready")

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def stop(self) -> None:
        if self.proc and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        if getattr(self, "log", None):
            self.log.close()
