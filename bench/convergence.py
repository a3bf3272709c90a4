"""Noise against samples per pixel at a real image size: stratification kept in tiles.

Mitsuba's own Cornell box (tests/data/mitsuba_cornell_box.toml), rendered
through our camera at each spp twice with independent seeds: the Monte
Carlo noise is ``rms(a - b) / sqrt(2)`` (no reference image needed; the path
tracer is unbiased). The fitted log-log slope is what the noise issue asks
to be -0.65 or steeper from 16 to 256 spp at 1000 x 750; a memory budget can
force tiles to show they keep it.

Usage
-----
    .venv/bin/python bench/convergence.py [--size 1000x750] [--spp 16 64 256] [--memory-gb G]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def main() -> int:
    from render.api import load_config
    from render.frame import open_engine
    from render.seeds import FrameSeeds

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", default="1000x750")
    ap.add_argument("--spp", type=int, nargs="+", default=[16, 64, 256])
    ap.add_argument("--memory-gb", type=float, default=4.0)
    args = ap.parse_args()
    w, h = (int(x) for x in args.size.split("x"))
    loaded = load_config({
        "scene": {"file": str(ROOT / "tests" / "data" / "mitsuba_cornell_box.toml")},
        "camera": {"width": w, "height": h, "fov_deg": 39.3077, "position": [0.0, 0.0, 3.9], "look_at": [0.0, 0.0, 0.0]},
        "render": {"spp": max(args.spp), "max_depth": 8, "memory_gb": args.memory_gb},
    })
    engine = open_engine(loaded)
    tiles = engine.spec.tiles
    print(f"{w} x {h}, {tiles.count} tile(s) of {tiles.width} x {tiles.height}\n\n| spp | noise (rms) | seconds |\n|---|---|---|")
    noise = []
    for k, n in enumerate(args.spp):
        t0 = time.perf_counter()
        a, b = (engine.radiance(engine.pass_counts(n), [s]) for s in FrameSeeds(7, k).mitsuba(2))
        noise.append(float(np.sqrt(np.mean((a.astype(np.float64) - b) ** 2) / 2.0)))
        print(f"| {n} | {noise[-1]:.6f} | {time.perf_counter() - t0:.0f} |", flush=True)
    slope = np.polyfit(np.log(args.spp), np.log(noise), 1)[0]
    print(f"\nslope {slope:.3f} (noise ~ spp^{slope:.2f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
