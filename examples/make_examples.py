#!/usr/bin/env python3
"""Regenerates the bundled example height maps (16-bit grayscale PNG, tileable).

    /usr/bin/python3 examples/make_examples.py

Deterministic: fixed seeds, so the committed files are exactly what this script writes.
"""
import os
import struct
import zlib

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))


def write_png16(path, h):
    """Writes h (2-D float array in [0,1]) as a 16-bit grayscale PNG."""
    data = np.clip(np.round(h * 65535.0), 0, 65535).astype(">u2")
    rows, cols = data.shape
    raw = b"".join(b"\x00" + data[r].tobytes() for r in range(rows))

    def chunk(tag, payload):
        body = tag + payload
        return struct.pack(">I", len(payload)) + body + struct.pack(">I", zlib.crc32(body))

    png = b"\x89PNG\r\n\x1a\n"
    png += chunk(b"IHDR", struct.pack(">IIBBBBB", cols, rows, 16, 0, 0, 0, 0))
    png += chunk(b"IDAT", zlib.compress(raw, 9))
    png += chunk(b"IEND", b"")
    with open(path, "wb") as f:
        f.write(png)


def tileable_noise(n, octaves, seed):
    """Sum of random-phase Fourier modes: periodic, so the map tiles."""
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:n, 0:n] / n
    h = np.zeros((n, n))
    for o in range(octaves):
        f = 2 ** o
        for _ in range(6):
            kx, ky = rng.integers(-f, f + 1, size=2)
            if kx == 0 and ky == 0:
                continue
            h += np.cos(2 * np.pi * (kx * x + ky * y) + rng.uniform(0, 2 * np.pi)) / (f ** 1.2)
    return (h - h.min()) / (h.max() - h.min())


def rocks(n=256):
    """Rounded stones on a noisy ground: smooth bumps, sharp contacts, deep crevices."""
    rng = np.random.default_rng(7)
    y, x = np.mgrid[0:n, 0:n].astype(float)
    h = 0.15 * tileable_noise(n, 6, 11)
    for _ in range(40):
        cx, cy = rng.uniform(0, n, size=2)
        r = rng.uniform(8, 28)
        # Periodic distance, so stones cross the seams and the map still tiles.
        dx = (x - cx + n / 2) % n - n / 2
        dy = (y - cy + n / 2) % n - n / 2
        d2 = 1.0 - (dx * dx + dy * dy) / (r * r)
        stone = np.sqrt(np.clip(d2, 0, None)) * r / 28.0
        h = np.maximum(h, 0.1 + 0.6 * stone)
    return (h - h.min()) / (h.max() - h.min())


if __name__ == "__main__":
    write_png16(os.path.join(HERE, "rocks.png"), rocks())
    print("wrote examples/rocks.png")
