"""Do physics placements stay at rest when simulated again? Each heap re-simulated 1 s in a fresh world, with and without the restart check.

For each frame, the same draws and start poses are dropped twice, side
by side: as ``place`` drops them (``simulate``'s restart check: a rest is
accepted once a fresh world built at its poses moves nothing past the
rest thresholds in 1 s) and as before the check (the first rest is final). Each
result is then simulated for 1 s more in a fresh PyBullet world from its
poses (zero velocities, no rest test), as
``tests/placement/test_physics.py::test_at_rest_one_second_later`` does,
and the largest displacement of a render-mesh vertex (the file as trimesh
reads it) and the largest turn are reported, against the acceptance limits
of 1 mm and 1 degree. Heaps: the bin of the placement tests
(``bin_table()``, seed 7, frames 0-23: 14-18 test meshes), and with
``--tabletop`` bench/tabletop.py's 20 shipped assets on its table (seed 0).
Each drop is timed in CPU seconds of this process (the two kinds
interleaved, so that other jobs slow both alike).

Usage
-----
    .venv/bin/python bench/rest.py [--bin-frames 24] [--tabletop-frames 0]

Prints a line a heap and a summary; writes bench/results/rest.json.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
RESULTS = ROOT / "bench" / "results"

#: the acceptance limits: no render-mesh point moves more than 1 mm, no object turns more than 1 degree, in 1 s more
LIMIT_M, LIMIT_DEG = 1e-3, 1.0
#: metres per unit of a placement group's ``units``
METRES = {"m": 1.0, "cm": 0.01, "mm": 0.001}
#: the plain rest test's window, as before the restart check (without the check: at rest once mean speeds over it are below the thresholds)
BEFORE_REST_WINDOW_S = 0.5


def render_points(plan, drawn, cache: dict) -> list[np.ndarray]:
    """Each drawn object's render-mesh vertices in its own frame (metres, scaled), read by trimesh (not by the placement code)."""
    import trimesh

    out = []
    for g, a, scale, _ in drawn:
        path = plan.assets[g][a].file
        if path not in cache:
            cache[path] = trimesh.load(path, force="mesh", process=False).vertices * METRES[plan.spec.groups[g].units]
        out.append(cache[path] * scale)
    return out


def drop(plan, seed: int, frame: int, restart_check: bool):
    """``place``'s simulation of a frame (the same draws and start poses), with or without the restart check: (bodies, points, result, CPU seconds)."""
    from render.placement.physics import RESTART_CHECK_S, simulate
    from render.placement.place import _bodies, _draw, _start_poses
    from render.seeds import FrameSeeds

    rng = FrameSeeds(seed, frame).vary_rng("placement")
    drawn = _draw(plan, rng)
    bodies = _bodies(plan, drawn)
    start = _start_poses(plan, bodies, rng)
    for b in bodies:
        b.collision_obj  # made before the clock starts, as plan.bodies keeps them across frames
    spec = plan.spec
    t = time.process_time()
    sim = simulate(bodies, start, plan.support, spec.settle_s, time_step_s=spec.time_step_s, solver_iterations=spec.solver_iterations,
                   rest_speed_mps=spec.rest_speed_mps, rest_angular_speed_dps=spec.rest_angular_speed_dps, rest_window_s=spec.rest_window_s if restart_check else BEFORE_REST_WINDOW_S,
                   restart_check_s=RESTART_CHECK_S if restart_check else 0.0)
    return drawn, bodies, sim, time.process_time() - t


def one_second_later(plan, drawn, bodies, sim, cache: dict) -> tuple[float, float]:
    """The largest render-mesh vertex displacement (m) and turn (deg) of the objects left on the support over 1 s more, in a fresh world."""
    from render.placement.physics import simulate

    kept = [i for i in range(len(bodies)) if i not in sim.fallen]
    points = render_points(plan, [drawn[i] for i in kept], cache)
    poses = [sim.poses[i] for i in kept]
    later = simulate([bodies[i] for i in kept], poses, plan.support, 1.0, time_step_s=plan.spec.time_step_s,
                     solver_iterations=plan.spec.solver_iterations, rest_speed_mps=None)
    moved = turned = 0.0
    for p, before, after in zip(points, poses, later.poses):
        a, b = p @ before[:3, :3].T + before[:3, 3], p @ after[:3, :3].T + after[:3, 3]
        moved = max(moved, float(np.linalg.norm(b - a, axis=1).max()))
        turned = max(turned, float(np.degrees(np.arccos(np.clip((np.trace(before[:3, :3].T @ after[:3, :3]) - 1) / 2, -1, 1)))))
    return moved, turned


def bin_plan(work: Path):
    """The placement tests' bin (tests/placement/conftest.py) and ``bin_table()``."""
    import trimesh

    from render.placement.place import load_placement
    from render.scene.description import Scene
    from tests.placement.shapes import bin_walls, write_shapes
    from tests.placement.test_physics import bin_table

    write_shapes(work / "assets")
    trimesh.util.concatenate(bin_walls(floor_y_m=0.5)).export(work / "bin.ply")
    scene = Scene.model_validate({"objects": [{"name": "bin", "shape": "mesh", "file": str(work / "bin.ply")}]})
    return load_placement(bin_table(), work / "config.toml", scene, cache_dir=work / "cache")


def heaps(name: str, plan, seed: int, frames: int, cache: dict) -> list[dict]:
    from render.placement.place import PlacementError

    rows = []
    for frame in range(frames):
        row = {"heap": name, "frame": frame}
        try:
            for kind in (("check", "before") if frame % 2 else ("before", "check")):
                drawn, bodies, sim, cpu = drop(plan, seed, frame, kind == "check")
                moved, turned = one_second_later(plan, drawn, bodies, sim, cache)
                row[kind] = {"cpu_s": cpu, "simulated_s": sim.time_s, "settled": sim.settled, "restarts": sim.restarts,
                             "fallen": len(sim.fallen), "objects": len(bodies), "moved_m": moved, "turned_deg": turned,
                             "over": moved > LIMIT_M or turned > LIMIT_DEG}
        except PlacementError as e:
            print(f"{name} frame {frame}: {e}", flush=True)
            continue
        rows.append(row)
        print(f"{name} frame {frame} ({row['check']['objects']} objects): "
              + "; ".join(f"{k} {r['moved_m'] * 1e3:.2f} mm {r['turned_deg']:.2f} deg, settled {r['settled']}, restarts {r['restarts']}, "
                          f"{r['simulated_s']:.2f} s simulated, {r['cpu_s']:.2f} s CPU" for k, r in ((k, row[k]) for k in ("before", "check"))),
              flush=True)
    return rows


def summary(rows: list[dict], kind: str) -> dict:
    r = [row[kind] for row in rows]
    settled = [x for x in r if x["settled"]]
    return {"heaps": len(r), "settled": len(settled), "over_limit": sum(x["over"] for x in r),
            "over_limit_settled": sum(x["over"] for x in settled),
            "worst_settled_mm": max((x["moved_m"] * 1e3 for x in settled), default=0.0),
            "worst_settled_deg": max((x["turned_deg"] for x in settled), default=0.0),
            "cpu_s_per_frame": float(np.mean([x["cpu_s"] for x in r])), "simulated_s_per_frame": float(np.mean([x["simulated_s"] for x in r]))}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bin-frames", type=int, default=24)
    ap.add_argument("--tabletop-frames", type=int, default=0)
    args = ap.parse_args()

    work = Path(tempfile.mkdtemp(prefix="bench-rest-"))
    out, cache = {}, {}
    try:
        if args.bin_frames:
            out["bin"] = heaps("bin", bin_plan(work), 7, args.bin_frames, cache)
        if args.tabletop_frames:
            from bench.tabletop import scene_and_plan

            out["tabletop"] = heaps("tabletop", scene_and_plan(work)[1], 0, args.tabletop_frames, cache)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    for name, rows in list(out.items()):
        out[f"{name}_summary"] = {kind: summary(rows, kind) for kind in ("before", "check")}
        for kind, s in out[f"{name}_summary"].items():
            print(f"{name}, {kind}: {s['settled']} of {s['heaps']} settled; over 1 mm / 1 deg in 1 s more: {s['over_limit']} "
                  f"({s['over_limit_settled']} of the settled, worst settled {s['worst_settled_mm']:.2f} mm {s['worst_settled_deg']:.2f} deg); "
                  f"{s['cpu_s_per_frame']:.3f} s CPU, {s['simulated_s_per_frame']:.2f} s simulated per frame")
    out.update({"cores": os.cpu_count(), "load_average": os.getloadavg()})
    print(f"load average {os.getloadavg()[0]:.1f}")
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "rest.json").write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
