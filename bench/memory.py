"""Peak resident memory of whole `render image` processes at real sensor sizes.

Each size renders ``configs/dataset_orbit.toml``'s frame (thin lens, sensor
stage, ISP, EXR + PNG + raw TIFF + DNG) in its own process; the peak is the
process's ``ru_maxrss`` as the kernel reports it (``resource.RUSAGE_CHILDREN``
after each child). Printed beside the budget ``render.memory_gb`` and the
tile plan (``render.engine.tiles``) the render used.

Usage
-----
    .venv/bin/python bench/memory.py [--spp N] [--memory-gb G] [--sizes 640x480 1920x1080 4000x3000]
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import tomllib

ROOT = Path(__file__).resolve().parents[1]
RENDER = str(Path(sys.executable).with_name("render"))


def toml_text(d: dict, prefix: str = "") -> str:
    """A minimal TOML writer for the nested tables of one config (numbers, strings, booleans, lists)."""
    flat, tables = [], []
    for k, v in d.items():
        if isinstance(v, dict):
            tables.append(toml_text(v, f"{prefix}{k}."))
        else:
            flat.append(f"{k} = {json.dumps(v)}")
    head = f"[{prefix[:-1]}]\n" if prefix and flat else ""
    return head + "\n".join(flat) + "\n" + "".join(tables)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spp", type=int, default=256)
    ap.add_argument("--memory-gb", type=float, default=4.0)
    ap.add_argument("--sizes", nargs="+", default=["640x480", "1920x1080", "4000x3000"])
    args = ap.parse_args()
    base = tomllib.loads((ROOT / "configs" / "dataset_orbit.toml").read_text())
    base.pop("dataset")
    base["scene"]["file"] = str(ROOT / "scenes" / "cornell_box.toml")
    print("| size | spp | memory_gb | tiles | peak RSS (GB) | wall (s) |\n|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for size in args.sizes:
            w, h = (int(x) for x in size.split("x"))
            cfg = dict(base, name="memory", camera=dict(base["camera"], width=w, height=h),
                       render=dict(base.get("render", {}), spp=args.spp, memory_gb=args.memory_gb),
                       outputs={"exr": True, "png": True, "raw": True, "dng": True})
            path = Path(tmp) / f"memory_{size}.toml"
            path.write_text(toml_text(cfg))
            t0 = time.perf_counter()
            subprocess.run([RENDER, "image", str(path), "--out", str(Path(tmp) / size), "--quiet"], check=True)
            wall = time.perf_counter() - t0
            peak_gb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss * 1024 / 1e9  # kB, largest child so far
            tiles = json.loads((Path(tmp) / size / "memory.json").read_text())["render"]["tiles"]
            print(f"| {w} x {h} | {args.spp} | {args.memory_gb:g} | {tiles['count']} of {tiles['size'][0]} x {tiles['size'][1]} "
                  f"| {peak_gb:.2f} | {wall:.0f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
