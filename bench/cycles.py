"""The default render against Blender's Cycles at equal noise: the same Cornell box, side by side in one run.

Mitsuba's own Cornell box (tests/data/mitsuba_cornell_box.toml, the scene of
bench/samplers.py and of DESIGN.md's Cycles figures) at 320 x 240, path depth
8, rendered by our engine with the default sampler (``render.sampler``'s
default, multijitter) and by Cycles (Blender 4.5 as the ``bpy`` module,
bench/_cycles_worker.py in its own environment; CPU, 2 threads, path tracing,
the same depth, no denoiser, no clamping, its default Sobol/blue-noise
pattern, a 1-pixel box filter as our film's).

* **Same scene**: the worker gets our scene's triangles in the world frame
  (each object's unit shape through :func:`render.engine.scene_builder.object_to_world`,
  one-sided as Mitsuba's BSDFs and area lights are, unless the material is
  two-sided), its reflectances and the light's radiance, and our pinhole
  camera (position, look-at, horizontal field of view).
* **Same pixels**: both render the centred ``--crop`` of the 320 x 240 frame
  (our camera's tile, :mod:`render.engine.tiles`; Cycles' render border,
  cropped).
* **References first**: each renderer renders two halves of ``--ref-spp``
  each (two seeds); their means must agree, per channel over the crop, within 4
  standard errors of the difference (both are unbiased estimates of one
  integral: only Monte Carlo noise may part them), and per pixel the mean
  squared difference over the two references' own variances (from their
  halves) must be at most 1.1 (1 for the same image; the estimate's spread
  over 57 600 pixel channels is 0.006): a shifted pixel grid, another filter
  or a missing bounce shows there first.
* **RMSE**: each render at each ``--spp`` against its own renderer's
  reference, the reference's variance subtracted (so the RMSE is the
  render's); two seeds per spp, interleaved ours, Cycles, ours, Cycles.
* **Time**: wall time of each render; ours without Dr.Jit's LLVM compilation
  (as bench/samplers.py), Cycles' ``bpy.ops.render.render`` (its scene sync
  and BVH build included: it pays them every render; the first render of
  each is a warm-up, not counted). The equal-noise ratio at each of our spp:
  the time Cycles takes to reach our RMSE (its log RMSE against log time,
  interpolated between its spp, extrapolated by its end slopes) over ours.

Usage
-----
    make bench-cycles      # installs bpy into .venv-cycles first (370 MB; not part of make test)
    .venv/bin/python bench/cycles.py --blender-python .venv-cycles/bin/python [--spp 4 16 64 256] [--ref-spp 1024] [--crop 160x120]

Writes bench/results/cycles.json.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))
RESULTS = ROOT / "bench" / "results"
SCENE = ROOT / "tests" / "data" / "mitsuba_cornell_box.toml"
CAMERA = {"fov_deg": 39.3077, "position": [0.0, 0.0, 3.9], "look_at": [0.0, 0.0, 0.0]}
WIDTH, HEIGHT, MAX_DEPTH = 320, 240, 8

#: Mitsuba's unit rectangle and cube (the shapes object_to_world maps), and each face's outward normal
_RECT = ([(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)], [(0, 1, 2, 3)], [(0, 0, 1)])
_CUBE_V = [(x, y, z) for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]
_CUBE_F = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
_CUBE_N = [(-1, 0, 0), (1, 0, 0), (0, -1, 0), (0, 1, 0), (0, 0, -1), (0, 0, 1)]


def _faces_outward(vertices: np.ndarray, faces, normals, M: np.ndarray) -> list:
    """Each quad's vertex order turned so that its right-handed normal is the shape's outward (front) one."""
    out = []
    for f, n in zip(faces, normals):
        v = vertices[list(f)]
        front = M[:3, :3] @ np.asarray(n, float)  # a normal's direction under a rotation and positive scale
        out.append(list(f) if np.cross(v[1] - v[0], v[2] - v[0]) @ front > 0 else list(reversed(f)))
    return out


def scene_spec(crop, threads: int) -> dict:
    """What the Cycles worker builds: our loaded scene's triangles, materials, light and camera."""
    from render.api import load_config
    from render.engine.scene_builder import object_to_world

    loaded = load_config({"scene": {"file": str(SCENE)}, "camera": {"width": WIDTH, "height": HEIGHT, **CAMERA},
                          "render": {"spp": 1, "max_depth": MAX_DEPTH}})
    meshes = []
    for obj in loaded.scene.objects:
        unit = {"rectangle": _RECT, "box": (_CUBE_V, _CUBE_F, _CUBE_N)}.get(obj.shape)
        if unit is None:
            raise SystemExit(f"{SCENE}: {obj.name}: shape {obj.shape!r} has no mesh in this bench")
        M = object_to_world(obj)
        v = (np.c_[np.asarray(unit[0], float), np.ones(len(unit[0]))] @ M.T)[:, :3]
        mat = loaded.scene.material_of(obj)
        if mat.type != "diffuse" or not isinstance(mat.color, list):
            raise SystemExit(f"{SCENE}: {obj.name}: only plain diffuse materials are mapped to Cycles here")
        meshes.append({"name": obj.name, "vertices": v.tolist(), "faces": _faces_outward(v, unit[1], unit[2], M),
                       "reflectance": [float(c) for c in mat.color], "two_sided": bool(mat.two_sided),
                       "radiance": None if obj.emitter is None else [float(c) for c in obj.emitter.radiance]})
    return {"meshes": meshes, "camera": {**CAMERA, "width": WIDTH, "height": HEIGHT}, "crop": list(crop),
            "max_depth": MAX_DEPTH, "threads": threads}


class Cycles:
    """The worker process (bench/_cycles_worker.py under the bpy environment's Python), one request at a time."""

    def __init__(self, python: str, spec: dict, scratch: Path):
        self.scratch = scratch
        path = scratch / "scene.json"
        path.write_text(json.dumps(spec))
        self.proc = subprocess.Popen([python, str(ROOT / "bench" / "_cycles_worker.py"), str(path)], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, text=True, bufsize=1)
        self.count = 0

    def render(self, spp: int, seed: int) -> tuple[np.ndarray, float]:
        self.count += 1
        out = self.scratch / f"cycles_{self.count}.npy"
        self.proc.stdin.write(json.dumps({"spp": spp, "seed": seed, "out": str(out)}) + "\n")
        self.proc.stdin.flush()
        for line in self.proc.stdout:
            if line.startswith("@@ "):
                return np.load(out).astype(np.float64), json.loads(line[3:])["seconds"]
        raise RuntimeError(f"the Cycles worker ended (exit status {self.proc.wait()})")

    def close(self) -> None:
        self.proc.stdin.close()
        self.proc.wait()


def reference(renderer, spp: int, seeds) -> dict:
    """Two renders of ``spp`` each: their mean, and the variance of that mean per pixel channel (``(a - b)^2 / 4``)."""
    (a, ta), (b, tb) = (renderer.render(spp, s) for s in seeds)
    return {"mean": (a + b) / 2.0, "var": (a - b) ** 2 / 4.0, "seconds": ta + tb}


def agreement(ours: dict, theirs: dict) -> dict:
    """The two references: per channel mean difference in standard errors, per pixel mean squared difference over variances."""
    d = ours["mean"] - theirs["mean"]
    n = d.shape[0] * d.shape[1]
    var = ours["var"] + theirs["var"]
    channel_means = [float(ours["mean"][..., c].mean()) for c in range(3)], [float(theirs["mean"][..., c].mean()) for c in range(3)]
    # the mean over the crop of a channel: its variance is the sum of the pixels' variances over n^2
    z = [float(d[..., c].mean() / np.sqrt(var[..., c].sum() / n**2)) for c in range(3)]
    ratio = float((d**2).mean() / var.mean())
    return {"ours": channel_means[0], "cycles": channel_means[1],
            "relative": [o / c - 1.0 for o, c in zip(*channel_means)], "z": z, "pixel_ratio": ratio,
            "pixel_ratio_se": float(np.sqrt(2.0 / (3 * n))),
            "agree": bool(max(abs(x) for x in z) <= 4.0 and ratio <= 1.1)}


def rmse(img: np.ndarray, ref: dict) -> float:
    """The render's RMSE: its mean squared difference to the reference less the reference's own variance."""
    return float(np.sqrt(max(((img - ref["mean"]) ** 2).mean() - ref["var"].mean(), 0.0)))


def time_to_reach(target: float, rows: list[dict]) -> float:
    """The time at which a renderer's RMSE falls to ``target``: log RMSE against log time, piecewise linear."""
    t = np.log([r["seconds"] for r in rows])
    e = np.log([r["rmse"] for r in rows])
    k = int(np.clip(np.searchsorted(-e, -np.log(target)), 1, len(rows) - 1))  # the segment around it (RMSE falls with time)
    slope = (e[k] - e[k - 1]) / (t[k] - t[k - 1])
    return float(np.exp(t[k - 1] + (np.log(target) - e[k - 1]) / slope))


def main() -> int:
    from samplers import Crop

    from render.engine.config import RenderCfg
    from render.seeds import FrameSeeds

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--blender-python", default=str(ROOT / ".venv-cycles" / "bin" / "python"), help="a Python with bpy 4.5")
    ap.add_argument("--spp", type=int, nargs="+", default=[4, 16, 64, 256])
    ap.add_argument("--ref-spp", type=int, default=1024, help="spp of each of the reference's two halves (a square: multijitter rounds others up)")
    ap.add_argument("--crop", default="160x120", help="centred crop of the 320 x 240 frame, rendered by both")
    ap.add_argument("--threads", type=int, default=2, help="Cycles' threads (ours: Dr.Jit's pool, every core)")
    args = ap.parse_args()
    if not Path(args.blender_python).exists():
        print(f"{args.blender_python}: no such Python: `make bench-cycles` installs bpy into .venv-cycles", file=sys.stderr)
        return 2
    cw, ch = (int(x) for x in args.crop.split("x"))
    crop = ((WIDTH - cw) // 2, (HEIGHT - ch) // 2, cw, ch)
    sampler = RenderCfg().sampler
    t_start = time.perf_counter()
    with tempfile.TemporaryDirectory() as d:
        ours = Crop(sampler, WIDTH, HEIGHT, crop)
        cycles = Cycles(args.blender_python, scene_spec(crop, args.threads), Path(d))
        try:
            for r in (ours, cycles):  # warm-up: our kernel compiles, Cycles loads its kernels and the scene
                r.render(1, 1)
            seeds = FrameSeeds(21).mitsuba(2)
            refs = {}
            for name, r in (("ours", ours), ("cycles", cycles)):
                refs[name] = reference(r, args.ref_spp, [int(s) for s in seeds])
                print(f"reference {name}: 2 x {args.ref_spp} spp in {refs[name]['seconds']:.1f} s", flush=True)
            check = agreement(refs["ours"], refs["cycles"])
            print("references: channel means ours " + ", ".join(f"{x:.5f}" for x in check["ours"]) + "; Cycles "
                  + ", ".join(f"{x:.5f}" for x in check["cycles"]) + "; relative " + ", ".join(f"{x:+.4%}" for x in check["relative"])
                  + f"; z {', '.join(f'{x:+.2f}' for x in check['z'])} (limit 4); per-pixel squared difference / variances "
                  f"{check['pixel_ratio']:.3f} +- {check['pixel_ratio_se']:.3f} (limit 1.1): " + ("agree" if check["agree"] else "DISAGREE"), flush=True)
            rows = {"ours": [], "cycles": []}
            for k, n in enumerate(args.spp):
                got = {"ours": [], "cycles": []}
                for seed in FrameSeeds(22, k).mitsuba(2):
                    for name, r in (("ours", ours), ("cycles", cycles)):
                        img, t = r.render(n, int(seed))
                        got[name].append((rmse(img, refs[name]), t))
                for name in rows:
                    e = float(np.sqrt(np.mean([x[0] ** 2 for x in got[name]])))
                    t = float(np.mean([x[1] for x in got[name]]))
                    rows[name].append({"spp": n, "rmse": e, "seconds": t, "msamples_per_s": cw * ch * n / t / 1e6})
                    print(f"  {name} {n} spp: RMSE {e:.5f}, {t:.3f} s", flush=True)
        finally:
            cycles.close()
    for row in rows["ours"]:
        row["cycles_seconds_at_equal_rmse"] = time_to_reach(row["rmse"], rows["cycles"])
        row["equal_noise_ratio"] = row["cycles_seconds_at_equal_rmse"] / row["seconds"]
    slopes = {name: float(np.polyfit(np.log([r["spp"] for r in rs]), np.log([r["rmse"] for r in rs]), 1)[0]) for name, rs in rows.items()}
    out = {"sampler": sampler, "size": [WIDTH, HEIGHT], "crop": list(crop), "max_depth": MAX_DEPTH, "ref_spp": args.ref_spp,
           "references": check, "rows": rows, "slopes": slopes, "cycles_threads": args.threads, "load_average": os.getloadavg()}
    print(f"\nMitsuba's Cornell box, {WIDTH} x {HEIGHT}, the centred {cw} x {ch} px, depth {MAX_DEPTH}; ours: {sampler}; "
          f"Cycles: Blender 4.5, CPU, {args.threads} threads\n")
    print("| spp | ours: RMSE, s | Cycles: RMSE, s | ours: Msamples/s | Cycles: Msamples/s | Cycles' time to our RMSE / ours |")
    print("|---|---|---|---|---|---|")
    for o, c in zip(rows["ours"], rows["cycles"]):
        print(f"| {o['spp']} | {o['rmse']:.5f}, {o['seconds']:.3f} | {c['rmse']:.5f}, {c['seconds']:.3f} | {o['msamples_per_s']:.2f} | "
              f"{c['msamples_per_s']:.2f} | {o['equal_noise_ratio']:.2f} |")
    print(f"\nslope of log RMSE against log spp: ours {slopes['ours']:.3f}, Cycles {slopes['cycles']:.3f}")
    print(f"load average {', '.join(f'{x:.1f}' for x in out['load_average'])} (2 cores, shared); {time.perf_counter() - t_start:.0f} s in all")
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "cycles.json").write_text(json.dumps(out, indent=2))
    return 0 if check["agree"] else 1


if __name__ == "__main__":
    sys.exit(main())
