"""Noise against samples per pixel at a real image size: stratification kept in tiles.

Mitsuba's own Cornell box (tests/data/mitsuba_cornell_box.toml), rendered
through our camera at each spp twice with independent seeds: the Monte
Carlo noise is ``rms(a - b) / sqrt(2)`` (no reference image needed, so no
reference noise flattens the slope; the path tracer is unbiased). The fitted
log-log slope is what the noise issue asks to be -0.65 or steeper from 16
to 256 spp at 1000 x 750; a memory budget can force tiles to show they keep
it.

Where the noise is: the image is cut into 8 x 8 blocks, and the 1 % of
blocks with the largest variance at the highest spp (edges of the light and
of the boxes, where a pixel's footprint is discontinuous) are reported
apart: their share of the total variance at each spp, and the slope of the
other 99 % ("bulk"), which is the part of the image the many-dimensional
indirect light dominates. Samples per second are the two renders of a row
(both cores, whatever else runs on the machine: compare samplers only
within one run of similar load, or with ``bench/convergence.py`` runs
interleaved).

Usage
-----
    .venv/bin/python bench/convergence.py [--size 1000x750] [--spp 16 64 256] [--sampler multijitter]
                                          [--max-depth 8] [--memory-gb G] [--config CONFIG]

Writes bench/results/convergence_[<config>_]<sampler>_<size>_d<max depth>.json.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
RESULTS = ROOT / "bench" / "results"
#: block size (pixels) and share of the blocks reported apart
BLOCK, TOP = 8, 0.01


def block_variance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Per-block mean of ``(a - b)^2 / 2`` over pixels and channels, (H // BLOCK, W // BLOCK)."""
    d2 = ((a.astype(np.float64) - b) ** 2 / 2.0).mean(axis=2)
    H, W = (s // BLOCK * BLOCK for s in d2.shape)
    return d2[:H, :W].reshape(H // BLOCK, BLOCK, W // BLOCK, BLOCK).mean(axis=(1, 3))


def slope(spp, noise) -> float:
    return float(np.polyfit(np.log(spp), np.log(noise), 1)[0])


def main() -> int:
    from render.api import load_config
    from render.frame import open_engine
    from render.seeds import FrameSeeds

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", default="1000x750")
    ap.add_argument("--spp", type=int, nargs="+", default=[16, 64, 256])
    ap.add_argument("--sampler", default="multijitter", help="render.sampler (multijitter, stratified, orthogonal, independent, sobol)")
    ap.add_argument("--max-depth", type=int, default=8)
    ap.add_argument("--memory-gb", type=float, default=4.0)
    ap.add_argument("--config", help="render this config's scene and camera at --size instead of Mitsuba's Cornell box "
                                     "(its sensor width, field or focal length stay; its render.max_depth unless --max-depth is given)")
    args = ap.parse_args()
    w, h = (int(x) for x in args.size.split("x"))
    render = {"spp": max(args.spp), "max_depth": args.max_depth, "memory_gb": args.memory_gb, "sampler": args.sampler}
    if args.config:
        if "--max-depth" not in sys.argv:
            del render["max_depth"]
        loaded = load_config(args.config, {"camera.width": w, "camera.height": h, **{f"render.{k}": v for k, v in render.items()}})
        args.max_depth = loaded.cfg.render.max_depth
    else:
        loaded = load_config({
            "scene": {"file": str(ROOT / "tests" / "data" / "mitsuba_cornell_box.toml")},
            "camera": {"width": w, "height": h, "fov_deg": 39.3077, "position": [0.0, 0.0, 3.9], "look_at": [0.0, 0.0, 0.0]},
            "render": render,
        })
    engine = open_engine(loaded)
    tiles = engine.spec.tiles
    print(f"{args.config or 'Mitsuba Cornell box'}: {w} x {h}, {args.sampler}, max_depth {args.max_depth}, {tiles.count} tile(s) of {tiles.width} x {tiles.height}\n\n"
          "| spp | noise (rms) | top 1 % blocks' share of variance | Msamples/s |\n|---|---|---|---|")
    rows, blocks = [], []
    for k, n in enumerate(args.spp):
        counts = engine.pass_counts(n)
        t0 = time.perf_counter()
        a, b = (engine.radiance(counts, [s]) for s in FrameSeeds(7, k).mitsuba(2))
        seconds = time.perf_counter() - t0
        blocks.append(block_variance(a, b))
        noise = float(np.sqrt(np.mean((a.astype(np.float64) - b) ** 2) / 2.0))
        rows.append({"spp": n, "spp_taken": sum(counts), "noise": noise, "seconds": seconds, "msamples_per_s": 2 * w * h * sum(counts) / seconds / 1e6})
    top = np.argsort(blocks[-1].ravel())[::-1][:max(1, int(TOP * blocks[-1].size))]
    bulk = np.setdiff1d(np.arange(blocks[-1].size), top)
    for row, bv in zip(rows, blocks):
        row["top_share"] = float(bv.ravel()[top].sum() / bv.sum())
        row["bulk_noise"] = float(np.sqrt(bv.ravel()[bulk].mean()))
        print(f"| {row['spp']} | {row['noise']:.6f} | {row['top_share']:.2f} | {row['msamples_per_s']:.2f} |")
    result = {"size": [w, h], "sampler": args.sampler, "max_depth": args.max_depth, "tiles": tiles.count, "rows": rows,
              "slope": slope(args.spp, [r["noise"] for r in rows]), "bulk_slope": slope(args.spp, [r["bulk_noise"] for r in rows])}
    print(f"\nslope {result['slope']:.3f} (noise ~ spp^{result['slope']:.2f}); without the top 1 % blocks {result['bulk_slope']:.3f}")
    RESULTS.mkdir(parents=True, exist_ok=True)
    name = f"{Path(args.config).stem}_" if args.config else ""
    (RESULTS / f"convergence_{name}{args.sampler}_{w}x{h}_d{args.max_depth}.json").write_text(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
