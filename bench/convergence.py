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

With ``--reference SPP`` the script also measures what the noise issue
names: the RMSE of each render against one high-spp reference (rendered
once, with ``--reference-sampler``, its own seed), and that RMSE's slope.
The reference's own noise adds to every RMSE in quadrature and so flattens
that slope a little; the two-render noise has no such floor.

Usage
-----
    .venv/bin/python bench/convergence.py [--size 1000x750] [--spp 16 64 256] [--sampler multijitter [sobol ...]]
                                          [--max-depth 8] [--memory-gb G] [--config CONFIG]
                                          [--reference SPP] [--reference-sampler sobol]

Writes bench/results/convergence_[<config>_]<sampler>_<size>_d<max depth>.json per sampler.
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
    """Per-block mean of ``(a - b)^2 / 2`` over pixels and channels (float64 images), (H // BLOCK, W // BLOCK)."""
    d2 = ((a - b) ** 2 / 2.0).mean(axis=2)
    H, W = (s // BLOCK * BLOCK for s in d2.shape)
    return d2[:H, :W].reshape(H // BLOCK, BLOCK, W // BLOCK, BLOCK).mean(axis=(1, 3))


def slope(spp, noise) -> float:
    return float(np.polyfit(np.log(spp), np.log(noise), 1)[0])


def open_at(args, sampler: str, spp: int):
    """The engine of the measured scene at ``--size`` with ``sampler``, for up to ``spp`` (a config dict or ``--config``)."""
    from render.api import load_config
    from render.frame import open_engine

    w, h = args.width, args.height
    # render.spp sets the tiles (a launch stays below 2^31 samples): the measured renders keep theirs
    render = {"spp": spp, "max_depth": args.max_depth, "memory_gb": args.memory_gb,
              "sampler": sampler}
    if args.config:
        if not args.max_depth_given:
            del render["max_depth"]
        loaded = load_config(args.config, {"camera.width": w, "camera.height": h, **{f"render.{k}": v for k, v in render.items()}})
        args.max_depth = loaded.cfg.render.max_depth
    else:
        loaded = load_config({
            "scene": {"file": str(ROOT / "tests" / "data" / "mitsuba_cornell_box.toml")},
            "camera": {"width": w, "height": h, "fov_deg": 39.3077, "position": [0.0, 0.0, 3.9], "look_at": [0.0, 0.0, 0.0]},
            "render": render,
        })
    return open_engine(loaded)


def measure(args, sampler: str, reference: np.ndarray | None) -> dict:
    """Two independent renders per spp: noise, block shares and, given a reference, the RMSE against it."""
    from render.seeds import FrameSeeds

    w, h = args.width, args.height
    engine = open_at(args, sampler, max(args.spp))
    tiles = engine.spec.tiles
    print(f"\n{args.config or 'Mitsuba Cornell box'}: {w} x {h}, {sampler}, max_depth {args.max_depth}, "
          f"{tiles.count} tile(s) of {tiles.width} x {tiles.height}\n\n"
          "| spp | noise (rms) | RMSE against the reference | top 1 % blocks' share of variance | Msamples/s |\n"
          "|---|---|---|---|---|")
    rows, blocks = [], []
    for k, n in enumerate(args.spp):
        counts = engine.pass_counts(n)
        t0 = time.perf_counter()
        a, b = (engine.radiance(counts, [s]).astype(np.float64) for s in FrameSeeds(7, k).mitsuba(2))
        seconds = time.perf_counter() - t0
        blocks.append(block_variance(a, b))
        noise = float(np.sqrt(np.mean((a - b) ** 2) / 2.0))
        rows.append({"spp": n, "spp_taken": sum(counts), "noise": noise, "seconds": seconds,
                     "msamples_per_s": 2 * w * h * sum(counts) / seconds / 1e6})
        if reference is not None:  # both renders against the reference: twice the pixels, the same expectation
            rows[-1]["rmse_vs_reference"] = float(np.sqrt((np.mean((a - reference) ** 2) + np.mean((b - reference) ** 2)) / 2.0))
    top = np.argsort(blocks[-1].ravel())[::-1][:max(1, int(TOP * blocks[-1].size))]
    bulk = np.setdiff1d(np.arange(blocks[-1].size), top)
    for row, bv in zip(rows, blocks):
        row["top_share"] = float(bv.ravel()[top].sum() / bv.sum())
        row["bulk_noise"] = float(np.sqrt(bv.ravel()[bulk].mean()))
        rmse = f"{row['rmse_vs_reference']:.6f}" if reference is not None else "-"
        print(f"| {row['spp']} | {row['noise']:.6f} | {rmse} | {row['top_share']:.2f} | {row['msamples_per_s']:.2f} |")
    result = {"size": [w, h], "sampler": sampler, "max_depth": args.max_depth, "tiles": tiles.count, "rows": rows,
              "slope": slope(args.spp, [r["noise"] for r in rows]), "bulk_slope": slope(args.spp, [r["bulk_noise"] for r in rows])}
    print(f"\nslope {result['slope']:.3f} (noise ~ spp^{result['slope']:.2f}); without the top 1 % blocks {result['bulk_slope']:.3f}")
    if reference is not None:
        result["reference"] = {"spp": args.reference, "sampler": args.reference_sampler}
        result["reference_slope"] = slope(args.spp, [r["rmse_vs_reference"] for r in rows])
        print(f"RMSE against the {args.reference}-spp {args.reference_sampler} reference: slope {result['reference_slope']:.3f}")
    return result


def main() -> int:
    from render.seeds import FrameSeeds

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", default="1000x750")
    ap.add_argument("--spp", type=int, nargs="+", default=[16, 64, 256])
    ap.add_argument("--sampler", nargs="+", default=["multijitter"],
                    help="render.sampler, one row set each (multijitter, stratified, orthogonal, independent, sobol)")
    ap.add_argument("--max-depth", type=int, default=8)
    ap.add_argument("--memory-gb", type=float, default=4.0)
    ap.add_argument("--config", help="render this config's scene and camera at --size instead of Mitsuba's Cornell box "
                                     "(its sensor width, field or focal length stay; its render.max_depth unless --max-depth is given)")
    ap.add_argument("--reference", type=int, metavar="SPP", help="also the RMSE against one reference render at SPP spp")
    ap.add_argument("--reference-sampler", default="sobol", help="the reference's render.sampler (default sobol)")
    args = ap.parse_args()
    args.width, args.height = (int(x) for x in args.size.split("x"))
    args.max_depth_given = "--max-depth" in sys.argv
    reference = None
    if args.reference:
        t0 = time.perf_counter()
        engine = open_at(args, args.reference_sampler, args.reference)
        reference = engine.radiance(engine.pass_counts(args.reference), [FrameSeeds(7, 1000).frame_seed]).astype(np.float64)
        print(f"reference: {args.reference} spp, {args.reference_sampler}, {time.perf_counter() - t0:.0f} s")
        del engine
    RESULTS.mkdir(parents=True, exist_ok=True)
    name = f"{Path(args.config).stem}_" if args.config else ""
    for sampler in args.sampler:
        result = measure(args, sampler, reference)
        (RESULTS / f"convergence_{name}{sampler}_{args.width}x{args.height}_d{args.max_depth}.json").write_text(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
