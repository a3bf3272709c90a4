"""The asset showcase rendered by us and by Blender's Cycles from the same glTF files: mean colour of each object.

Issue 22's check that a shipped asset looks as it does in Blender: the
showcase (configs/assets_showcase.toml, scenes/assets_showcase.toml: every
``assets/*.glb`` on the table) rendered by our engine and by Cycles, which
reads the very ``.glb`` files with Blender's own glTF importer
(bench/_cycles_showcase_worker.py, in the bpy environment of ``make
bench-cycles``). Each object is placed by the matrix our engine places it by
(:func:`render.engine.scene_builder.object_to_world`), seen through the same
pinhole camera.

* **The light**: the showcase's sun and sky is Mitsuba's ``sunsky`` model,
  which Cycles does not have (its sky textures are other models, of other
  brightness), so both renders here light the scene with what both define
  the same way: a constant sky of radiance ``SKY_RADIANCE`` and a
  directional sun of irradiance ``SUN_IRRADIANCE`` from where the
  showcase's sun stands (Paris, 21 June 2025, 16:00 CEST).
* **The table**: per object, the mean linear RGB radiance over the pixels
  our render's ground truth labels as that object (the same pixels in both:
  one camera, one geometry), and ours over Cycles' per channel. The glTF
  materials reach Mitsuba through our principled mapping
  (render.engine.materials) and Cycles through its importer's Principled
  BSDF: the two renderers' principled BSDFs are different models, so the
  ratios say how far they part, they are not expected to be 1.
* **The picture**: both renders side by side (the same sRGB encoding,
  clipped at 1), written to docs/images/cycles_showcase.png.

Usage
-----
    make bench-cycles   # installs bpy into .venv-cycles (370 MB; not part of make test)
    .venv/bin/python bench/cycles_showcase.py [--blender-python .venv-cycles/bin/python] [--size 400x225] [--spp 64]

Writes bench/results/cycles_showcase.json and docs/images/cycles_showcase.png; prints the Markdown table.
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
RESULTS = ROOT / "bench" / "results"
CONFIG = ROOT / "configs" / "assets_showcase.toml"
SCENE = ROOT / "scenes" / "assets_showcase.toml"
PICTURE = ROOT / "docs" / "images" / "cycles_showcase.png"
#: the light both renderers define alike (linear Rec.709 RGB): a pale blue sky, a warm white sun (W m^-2 sr^-1, W m^-2 per unit)
SKY_RADIANCE = [0.20, 0.25, 0.33]
SUN_IRRADIANCE = [2.6, 2.5, 2.3]
MAX_DEPTH = 8


def scene_text() -> str:
    """The showcase scene with absolute asset paths and the shared light in place of its sun and sky."""
    from render.scene.sun import sun_vector
    from render.validation import read_toml

    sky = next(light for light in read_toml(SCENE)["lights"] if light["type"] == "sunsky")
    sun = sun_vector(sky["latitude"], sky["longitude"], sky["timezone"], sky["year"], sky["month"], sky["day"], sky["hour"])
    text = SCENE.read_text().replace('file = "../', f'file = "{ROOT}/')
    text = text[:text.index("[[lights]]")]
    travel = ", ".join(f"{-float(c):.6f}" for c in sun)
    return text + (f'[[lights]]\ntype = "constant"\nradiance = {SKY_RADIANCE}\n\n'
                   f'[[lights]]\ntype = "directional"\ndirection = [{travel}]\nirradiance = {SUN_IRRADIANCE}\n')


def config_text(scene: Path, width: int, height: int, spp: int) -> str:
    from render.validation import read_toml

    cam = read_toml(CONFIG)["camera"]
    return (f'name = "cycles_showcase"\nseed = 0\n[scene]\nfile = "{scene}"\n[camera]\nwidth = {width}\nheight = {height}\n'
            f'fov_deg = {cam["fov_deg"]}\nposition = {cam["position"]}\nlook_at = {cam["look_at"]}\nup = {cam["up"]}\n'
            f'[render]\nspp = {spp}\nmax_depth = {MAX_DEPTH}\n')


def worker_spec(loaded, spp: int, threads: int) -> dict:
    """What the Cycles worker builds: each asset's file and object-to-world matrix, the ground, the light, the camera."""
    from render.engine.scene_builder import object_to_world

    assets, ground = [], None
    for obj in loaded.scene.objects:
        M = object_to_world(obj)
        if obj.shape == "asset":
            assets.append({"name": obj.name, "file": str(obj.file), "to_world": M.tolist()})
        elif obj.shape == "rectangle":  # the ground: Mitsuba's unit rectangle, its front (+z) up
            corners = np.c_[np.array([(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)], float), np.ones(4)] @ M.T
            ground = {"vertices": corners[:, :3].tolist(), "face": [0, 1, 2, 3],
                      "reflectance": [float(c) for c in loaded.scene.material_of(obj).color]}
        else:
            raise SystemExit(f"{SCENE}: {obj.name}: shape {obj.shape!r} is not mapped to Cycles here")
    cam = loaded.camera
    lights = {light.type: light for light in loaded.scene.lights}
    return {"assets": assets, "ground": ground, "sky_radiance": list(lights["constant"].radiance),
            "sun": {"direction": list(lights["directional"].direction), "irradiance": list(lights["directional"].irradiance)},
            "camera": {"width": cam.width, "height": cam.height, "fov_deg": loaded.cfg.camera.fov_deg,
                       "position": list(loaded.cfg.camera.position), "look_at": list(loaded.cfg.camera.look_at),
                       "up": list(loaded.cfg.camera.up)},
            "spp": spp, "max_depth": MAX_DEPTH, "threads": threads}


def srgb(radiance: np.ndarray) -> np.ndarray:
    """Linear RGB to 8-bit sRGB (IEC 61966-2-1), clipped at 1."""
    x = np.clip(radiance, 0.0, 1.0)
    return np.round(255.0 * np.where(x <= 0.0031308, 12.92 * x, 1.055 * x ** (1 / 2.4) - 0.055)).astype(np.uint8)


def main() -> int:
    from PIL import Image

    import render
    from render.io.atomic import atomic_path

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--blender-python", default=str(ROOT / ".venv-cycles" / "bin" / "python"), help="a Python with bpy 4.5")
    ap.add_argument("--size", default="400x225")
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--threads", type=int, default=2, help="Cycles' threads")
    args = ap.parse_args()
    if not Path(args.blender_python).exists():
        print(f"{args.blender_python}: no such Python: `make bench-cycles` installs bpy into .venv-cycles", file=sys.stderr)
        return 2
    w, h = (int(x) for x in args.size.split("x"))
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        (tmp / "scene.toml").write_text(scene_text())
        (tmp / "config.toml").write_text(config_text(tmp / "scene.toml", w, h, args.spp))
        loaded = render.load_config(tmp / "config.toml")
        t0 = time.perf_counter()
        frame = render.render_frame(loaded)
        ours_s = time.perf_counter() - t0
        (tmp / "spec.json").write_text(json.dumps(worker_spec(loaded, args.spp, args.threads)))
        t0 = time.perf_counter()
        subprocess.run([args.blender_python, str(ROOT / "bench" / "_cycles_showcase_worker.py"), str(tmp / "spec.json"), str(tmp / "cycles.npy")],
                       check=True, stdout=subprocess.DEVNULL)
        cycles_s = time.perf_counter() - t0
        theirs = np.load(tmp / "cycles.npy").astype(np.float64)
    ours = np.asarray(frame.radiance, np.float64)
    ids = np.asarray(frame.ground_truth["id"])
    rows = []
    for iid, obj in enumerate(loaded.scene.objects, start=1):
        mask = ids == iid
        if not mask.any():
            continue
        o, c = ours[mask].mean(axis=0), theirs[mask].mean(axis=0)
        rows.append({"object": obj.name, "pixels": int(mask.sum()), "ours": o.tolist(), "cycles": c.tolist(), "ratio": (o / c).tolist()})
    whole = {"ours": ours.reshape(-1, 3).mean(axis=0).tolist(), "cycles": theirs.reshape(-1, 3).mean(axis=0).tolist()}
    out = {"size": [w, h], "spp": args.spp, "max_depth": MAX_DEPTH, "sky_radiance": SKY_RADIANCE, "sun_irradiance": SUN_IRRADIANCE,
           "rows": rows, "whole_image": whole, "seconds": {"ours": ours_s, "cycles": cycles_s}, "load_average": os.getloadavg()}
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "cycles_showcase.json").write_text(json.dumps(out, indent=2))
    picture = np.concatenate([srgb(ours), np.full((h, 8, 3), 255, np.uint8), srgb(theirs)], axis=1)
    with atomic_path(PICTURE) as p:
        Image.fromarray(picture).save(p, format="PNG")

    def rgb(v):
        return ", ".join(f"{x:.4f}" for x in v)

    print(f"{w} x {h}, {args.spp} spp, depth {MAX_DEPTH}: ours {ours_s:.0f} s, Cycles {cycles_s:.0f} s (with its start and the glTF import)\n")
    print("| object | pixels | ours: mean RGB | Cycles: mean RGB | ours / Cycles |\n|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['object']} | {r['pixels']} | {rgb(r['ours'])} | {rgb(r['cycles'])} | {', '.join(f'{x:.3f}' for x in r['ratio'])} |")
    print(f"| whole image | {w * h} | {rgb(whole['ours'])} | {rgb(whole['cycles'])} | "
          f"{', '.join(f'{a / b:.3f}' for a, b in zip(whole['ours'], whole['cycles']))} |")
    print(f"\nload average {', '.join(f'{x:.1f}' for x in out['load_average'])} (2 cores, shared); picture: {PICTURE.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
