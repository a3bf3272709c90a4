"""Placement's cost per frame: 20 objects dropped with PyBullet (physics alone), or scattered with FCL.

The objects are the test meshes (tests/placement/shapes.py: a box, a ball,
a cylinder, a capsule and two non-convex solids, a torus and an L-shaped
prism, 3-10 cm), ``--objects`` of them per frame, dropped onto a 1.2 m x
0.9 m table top (a box) from a 0.4 m x 0.5 m x 0.4 m start region, with
the default keys (time step 1/240 s, 50 solver iterations, at rest when
every object moved < 1 mm/s and turned < 1 deg/s over 0.5 s). Each frame
is timed as ``place`` runs it (start poses, the simulation, poses out), the
decomposition cache warm, and again with PyBullet's own contact settings
(``render.placement.physics.ENGINE_PARAMETERS`` empty), frame by frame in
turn so that both see the same load; the simulated time gives the
real-time factor, and the decomposition of the six meshes is
timed cold (CoACD, an empty cache) against warm (the cache read), the
saving the cache is for. Scatter: the same objects stood upright on the
table, every candidate tested against the exact meshes.

Usage
-----
    .venv/bin/python bench/placement.py [--frames 10] [--objects 20] [--solver-iterations 50]

Prints a table and writes bench/results/placement.json.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
RESULTS = ROOT / "bench" / "results"

def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=10)
    ap.add_argument("--objects", type=int, default=20)
    ap.add_argument("--solver-iterations", type=int, default=50)
    args = ap.parse_args()

    from render.placement.place import load_placement, place
    from render.scene.description import Scene
    from tests.placement.shapes import COARSE, write_shapes

    work = Path(tempfile.mkdtemp(prefix="bench-placement-"))
    write_shapes(work / "assets")
    scene = Scene.model_validate({"objects": [{"name": "table", "shape": "box", "size": [1.2, 0.05, 0.9], "position": [0.0, 0.725, 0.0]}]})
    group = {"name": "objects", "assets": "assets/*.ply", "count": [args.objects, args.objects]}
    physics = {"method": "physics", "support": "table", "region": {"min": [-0.2, 0.8, -0.2], "max": [0.2, 1.3, 0.2]},
               "decomposition": COARSE, "solver_iterations": args.solver_iterations, "unsettled": "render", "groups": [group]}
    scatter = {"method": "scatter", "support": "table", "region": {"min": [-0.5, 0.7, -0.4], "max": [0.5, 0.8, 0.4]}, "groups": [group]}

    t = time.perf_counter()
    plan = load_placement(physics, work / "config.toml", scene, cache_dir=work / "cache")
    cold_s = time.perf_counter() - t
    t = time.perf_counter()
    plan = load_placement(physics, work / "config.toml", scene, cache_dir=work / "cache")
    warm_s = time.perf_counter() - t

    from render.placement import physics as engine

    ours = dict(engine.ENGINE_PARAMETERS)
    rows, baseline = [], []
    for frame in range(args.frames):  # ours and PyBullet's defaults frame by frame, so both see the same load
        for params, into in ((ours, rows), ({}, baseline)):
            engine.ENGINE_PARAMETERS = params
            t = time.perf_counter()
            arr = place(plan, 0, frame)
            wall = time.perf_counter() - t
            r = arr.report
            into.append({"frame": frame, "wall_s": wall, "simulated_s": r["time_s"], "settled": r["settled"], "fallen": len(r["fallen"]),
                         "objects": len(arr.objects)})
        print(f"physics frame {frame}: {rows[-1]['wall_s']:.3f} s for {rows[-1]['simulated_s']:.2f} s simulated, settled {rows[-1]['settled']}; "
              f"PyBullet's defaults {baseline[-1]['wall_s']:.3f} s for {baseline[-1]['simulated_s']:.2f} s", flush=True)
    engine.ENGINE_PARAMETERS = ours
    splan = load_placement(scatter, work / "config.toml", scene)
    scatter_s = []
    for frame in range(args.frames):
        t = time.perf_counter()
        place(splan, 0, frame)
        scatter_s.append(time.perf_counter() - t)

    walls = np.array([r["wall_s"] for r in rows])
    sims = np.array([r["simulated_s"] for r in rows])
    base = np.array([r["wall_s"] for r in baseline])
    out = {"objects": args.objects, "frames": args.frames, "solver_iterations": args.solver_iterations,
           "physics_s_per_frame": {"mean": float(walls.mean()), "max": float(walls.max())},
           "simulated_s_per_frame": {"mean": float(sims.mean()), "max": float(sims.max())},
           "real_time_factor": float(sims.sum() / walls.sum()),
           "pybullet_defaults_s_per_frame": {"mean": float(base.mean()), "max": float(base.max())}, "speedup": float(base.sum() / walls.sum()),
           "decomposition_cold_s": cold_s, "decomposition_cached_s": warm_s, "cache_speedup": cold_s / warm_s,
           "scatter_s_per_frame": {"mean": float(np.mean(scatter_s)), "max": float(np.max(scatter_s))},
           "frames_detail": rows, "cores": os.cpu_count(), "load_average": os.getloadavg()}
    print(f"physics: {walls.mean():.3f} s per frame (max {walls.max():.3f}) for {args.objects} objects, "
          f"{sims.mean():.2f} s simulated (x{out['real_time_factor']:.2f} real time); PyBullet's defaults {base.mean():.3f} s (x{out['speedup']:.2f})")
    print(f"decomposition of 6 meshes: {cold_s:.2f} s cold, {warm_s * 1e3:.1f} ms cached (x{out['cache_speedup']:.0f})")
    print(f"scatter: {np.mean(scatter_s):.3f} s per frame (max {np.max(scatter_s):.3f}); load average {os.getloadavg()[0]:.1f}")
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "placement.json").write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
