#!/usr/bin/env python3
"""Builds the installable add-on: hbake_blender.zip holding hbake_blender/ (this folder's add-on)
with the Python client package (client/python/hbake) inside it as hbake_blender/hbake, the one
source of both. Usage: build_zip.py OUT.zip. Install in Blender: Edit > Preferences > Add-ons >
Install..., pick the zip, enable "hbake"."""
import sys
import zipfile
from pathlib import Path

HERE = Path(__file__).resolve().parent


def build(out: Path) -> Path:
    out.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
        for src, prefix in ((HERE / "hbake_blender", "hbake_blender"),
                            (HERE.parent / "python" / "hbake", "hbake_blender/hbake")):
            for f in sorted(src.rglob("*.py")):
                z.write(f, f"{prefix}/{f.relative_to(src).as_posix()}")
    return out


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: build_zip.py OUT.zip")
    print(build(Path(sys.argv[1])))
