"""Placement's cost per frame: 20 objects dropped with PyBullet (physics alone), or scattered with FCL.

The objects are the test meshes (tests/placement/shapes.py: a box, a ball,
a cylinder, a capsule and two non-convex solids, a torus and an L-shaped
prism, 3-10 cm), ``--objects`` of them per frame, dropped onto a 1.2 m x
0.9 m table top (a box) from a 0.4 m x 0.5 m x 0.4 m start region, with
the default keys (time step 1/240 s, 50 solver iterations, at rest when
every object moved < 1 mm/s and turned < 1 deg/s over 0.5 s). Each frame
is timed as ``place`` runs it (start poses, the simulation, poses out), the
decomposition cache warm; side by side in the same run, the simulated time
gives the real-time factor, and the decomposition of the six meshes is
timed cold (CoACD, an empty cache) against warm (the cache read), the
saving the cache is for. Scatter: the same objects stood upright on the
table, every candidate tested against the exact meshes.

``--tabletop``: the physics frames are bench/tabletop.py's instead (20
shipped assets, the shipped dataset's placement keys, on the tabletop's
table; no scatter, no cold decomposition). ``--baseline``: each physics
frame is also simulated from the same start poses with the collision hulls
as they were before they were thinned (each part's shrunk hull whole,
:class:`Unthinned`) and PyBullet's contact breaking threshold (20 mm,
before it was 5 mm), the first rest final (no restart check, which came
later: bench/rest.py measures it alone), the two runs interleaved (the baseline first on odd
frames) and timed in CPU seconds of this process, so that other jobs on a
shared machine slow both alike; the ratio of the totals is reported.

Usage
-----
    .venv/bin/python bench/placement.py [--frames 10] [--objects 20] [--solver-iterations 50] [--tabletop] [--baseline]

Prints a table and writes bench/results/placement.json (placement_tabletop.json with ``--tabletop``).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time
from functools import cached_property
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
RESULTS = ROOT / "bench" / "results"

from render.placement.physics import Body, shrunk  # noqa: E402

#: PyBullet's own contact breaking threshold, which simulate used before
PYBULLET_CONTACT_BREAKING_M = 0.02
#: the rest test's window before the restart check (mean speeds over it below the thresholds: at rest)
BEFORE_REST_WINDOW_S = 0.5


class Unthinned(Body):
    """A body colliding as its parts' shrunk hulls whole, as before :func:`render.placement.physics.simplified` thinned them."""

    @cached_property
    def collision_obj(self) -> str:
        from render.placement.decompose import parts_obj

        return parts_obj([shrunk(part) - self.com for part in self.parts])


def baseline_s(plan, seed: int, frame: int, unthinned: dict) -> tuple[float, float]:
    """CPU seconds and simulated seconds of ``place``'s simulation of a frame as it was: :class:`Unthinned` bodies, a 20 mm contact breaking threshold, no restart check.

    The same draws and start poses as ``place(plan, seed, frame)``; each
    body's unthinned copy kept in ``unthinned`` across frames, as
    ``plan.bodies`` keeps the bodies.
    """
    from render.placement.physics import simulate
    from render.placement.place import _bodies, _draw, _start_poses
    from render.seeds import FrameSeeds

    rng = FrameSeeds(seed, frame).vary_rng("placement")
    bodies = _bodies(plan, _draw(plan, rng))
    start = _start_poses(plan, bodies, rng)
    spec = plan.spec
    copies = [unthinned.setdefault(id(b), Unthinned(b.parts)) for b in bodies]
    for c in copies:
        c.collision_obj  # made before the clock starts: plan.bodies keeps both kinds of bodies' OBJs across frames
    t = time.process_time()
    sim = simulate(copies, start, plan.support, spec.settle_s, time_step_s=spec.time_step_s, solver_iterations=spec.solver_iterations,
                   rest_speed_mps=spec.rest_speed_mps, rest_angular_speed_dps=spec.rest_angular_speed_dps, rest_window_s=BEFORE_REST_WINDOW_S,
                   contact_breaking_m=PYBULLET_CONTACT_BREAKING_M, restart_check_s=0.0)
    return time.process_time() - t, sim.time_s


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=10)
    ap.add_argument("--objects", type=int, default=20)
    ap.add_argument("--solver-iterations", type=int, default=50)
    ap.add_argument("--tabletop", action="store_true", help="bench/tabletop.py's 20 shipped assets on its table (physics only)")
    ap.add_argument("--baseline", action="store_true", help="also each frame as simulated before: hulls unthinned, 20 mm contact breaking")
    args = ap.parse_args()

    from render.placement.place import load_placement, place
    from render.scene.description import Scene
    from tests.placement.shapes import COARSE, write_shapes

    work = Path(tempfile.mkdtemp(prefix="bench-placement-"))
    out = {"frames": args.frames, "tabletop": args.tabletop}
    if args.tabletop:
        from bench.tabletop import scene_and_plan

        plan, names = scene_and_plan(work)[1:]
        out["objects"] = len(names)
    else:
        write_shapes(work / "assets")
        scene = Scene.model_validate({"objects": [{"name": "table", "shape": "box", "size": [1.2, 0.05, 0.9], "position": [0.0, 0.725, 0.0]}]})
        group = {"name": "objects", "assets": "assets/*.ply", "count": [args.objects, args.objects]}
        physics = {"method": "physics", "support": "table", "region": {"min": [-0.2, 0.8, -0.2], "max": [0.2, 1.3, 0.2]},
                   "decomposition": COARSE, "solver_iterations": args.solver_iterations, "unsettled": "render", "groups": [group]}
        t = time.perf_counter()
        plan = load_placement(physics, work / "config.toml", scene, cache_dir=work / "cache")
        cold_s = time.perf_counter() - t
        t = time.perf_counter()
        plan = load_placement(physics, work / "config.toml", scene, cache_dir=work / "cache")
        warm_s = time.perf_counter() - t
        out.update({"objects": args.objects, "solver_iterations": args.solver_iterations, "decomposition_cold_s": cold_s,
                    "decomposition_cached_s": warm_s, "cache_speedup": cold_s / warm_s})
        place(plan, 0, 0)  # the bodies and their collision OBJs made once, as plan.bodies keeps them (bench/tabletop.py's plan did it)

    rows, unthinned = [], {}
    for frame in range(args.frames):
        if args.baseline and frame % 2:
            base_cpu, base_sim = baseline_s(plan, 0, frame, unthinned)
        t, cpu = time.perf_counter(), time.process_time()
        arr = place(plan, 0, frame)
        wall, cpu = time.perf_counter() - t, time.process_time() - cpu
        if args.baseline and not frame % 2:
            base_cpu, base_sim = baseline_s(plan, 0, frame, unthinned)
        r = arr.report
        rows.append({"frame": frame, "wall_s": wall, "cpu_s": cpu, "simulated_s": r["time_s"], "settled": r["settled"],
                     "fallen": len(r["fallen"]), "objects": len(arr.objects),
                     **({"baseline_cpu_s": base_cpu, "baseline_simulated_s": base_sim} if args.baseline else {})})
        print(f"physics frame {frame}: {wall:.3f} s ({cpu:.3f} s CPU) for {r['time_s']:.2f} s simulated (x{r['time_s'] / wall:.2f} real time), "
              f"settled {r['settled']}, fallen {len(r['fallen'])}"
              + (f"; unthinned {base_cpu:.3f} s CPU for {base_sim:.2f} s simulated" if args.baseline else ""), flush=True)

    walls = np.array([r["wall_s"] for r in rows])
    sims = np.array([r["simulated_s"] for r in rows])
    out.update({"physics_s_per_frame": {"mean": float(walls.mean()), "max": float(walls.max())},
                "simulated_s_per_frame": {"mean": float(sims.mean()), "max": float(sims.max())},
                "real_time_factor": float(sims.sum() / walls.sum())})
    print(f"physics: {walls.mean():.3f} s per frame (max {walls.max():.3f}) for {out['objects']} objects, "
          f"{sims.mean():.2f} s simulated (x{out['real_time_factor']:.2f} real time)")
    if args.baseline:
        cpu, base = sum(r["cpu_s"] for r in rows), sum(r["baseline_cpu_s"] for r in rows)
        base_sims = np.array([r["baseline_simulated_s"] for r in rows])
        out["baseline"] = {"cpu_s_per_frame": base / len(rows), "cpu_s_per_frame_thinned": cpu / len(rows), "speedup": base / cpu,
                           "simulated_s_per_frame": float(base_sims.mean()),
                           "speedup_per_simulated_s": (base / base_sims.sum()) / (cpu / sims.sum())}
        print(f"against the unthinned hulls and 20 mm contact breaking: {base / len(rows):.3f} s CPU per frame -> {cpu / len(rows):.3f} s (x{base / cpu:.2f}; "
              f"per simulated second x{out['baseline']['speedup_per_simulated_s']:.2f}; simulated {base_sims.mean():.2f} s -> {sims.mean():.2f} s)")
    if not args.tabletop:
        scatter = {"method": "scatter", "support": "table", "region": {"min": [-0.5, 0.7, -0.4], "max": [0.5, 0.8, 0.4]},
                   "groups": [{"name": "objects", "assets": "assets/*.ply", "count": [args.objects, args.objects]}]}
        splan = load_placement(scatter, work / "config.toml", scene)
        scatter_s = []
        for frame in range(args.frames):
            t = time.perf_counter()
            place(splan, 0, frame)
            scatter_s.append(time.perf_counter() - t)
        out["scatter_s_per_frame"] = {"mean": float(np.mean(scatter_s)), "max": float(np.max(scatter_s))}
        print(f"decomposition of 6 meshes: {out['decomposition_cold_s']:.2f} s cold, {out['decomposition_cached_s'] * 1e3:.1f} ms cached "
              f"(x{out['cache_speedup']:.0f})")
        print(f"scatter: {np.mean(scatter_s):.3f} s per frame (max {np.max(scatter_s):.3f})")
    out.update({"frames_detail": rows, "cores": os.cpu_count(), "load_average": os.getloadavg()})
    print(f"load average {os.getloadavg()[0]:.1f}")
    shutil.rmtree(work, ignore_errors=True)
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / ("placement_tabletop.json" if args.tabletop else "placement.json")).write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
