"""Importing a big textured glTF, and rendering it, against Mitsuba loading the same data by hand.

The asset: a grid of ``--triangles`` triangles (4 meshes of a wavy sheet,
with normals and texture coordinates) with ``--texture`` x ``--texture``
textures (a base colour PNG, a packed metallic-roughness PNG, a normal-map
PNG), written once into a .glb (pygltflib) and, for the baseline, as the
same meshes in binary PLY files (trimesh) and the same textures as PNG
files (the metallic-roughness one split into a roughness and a metallic
PNG, as Mitsuba needs single-channel textures).

(1) Load: ours is the whole import, cold: ``read_asset`` (GLB parse, accessors,
three PNG decodes, the channel split, the file's SHA-256; the tangents glTF
asks for when a file has none are generated when first read, and the
renderer reads none) + ``build_dict`` + ``mi.load_dict`` of the scene, and
the same with a file that carries its TANGENT attribute (read, checked and
transformed); the baseline is ``mi.load_dict`` of ``ply`` shapes and
``bitmap`` textures by file name with the same principled BSDF and normal
map (Mitsuba reads and decodes the files itself). Fastest of ``--reps``
interleaved runs each; the ratio ours / baseline (target <= 1.5).

(2) Render: samples per second of the two loaded scenes (ours: a
``shapegroup`` + ``instance``; the baseline: plain meshes) with one
``perspective`` sensor and a ``path`` integrator, ``--size`` at ``--spp``,
a point light; compile excluded (one render first), fastest of ``--reps``
interleaved; the ratio baseline / ours of samples per second (target <=
1.05).

Usage
-----
    .venv/bin/python bench/assets.py [--triangles 1000000] [--texture 4096] [--reps 3] [--size 320x240] [--spp 16]

Writes bench/results/assets.json.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
RESULTS = ROOT / "bench" / "results"
PARTS = 4


def sheet(triangles: int, k: int):
    """Mesh k of the asset: a wavy grid (positions, faces, normals, uv) of about triangles / PARTS triangles."""
    n = max(2, int(np.sqrt(triangles / PARTS / 2)) + 1)
    u, v = np.meshgrid(np.linspace(0.0, 1.0, n), np.linspace(0.0, 1.0, n))
    x, y = u - 0.5 + k * 1.05 - 1.5, 0.5 - v
    z = 0.05 * np.sin(12 * u) * np.cos(9 * v)
    positions = np.stack([x, y, z], axis=-1).reshape(-1, 3).astype(np.float32)
    dzdu, dzdv = 0.6 * np.cos(12 * u) * np.cos(9 * v), -0.45 * np.sin(12 * u) * np.sin(9 * v)
    normals = np.stack([-dzdu, dzdv, np.ones_like(u)], axis=-1).reshape(-1, 3)
    normals = (normals / np.linalg.norm(normals, axis=1, keepdims=True)).astype(np.float32)
    i = np.arange(n - 1)
    a = (i[:, None] * n + i[None, :]).ravel()
    faces = np.concatenate([np.stack([a, a + n, a + 1], 1), np.stack([a + 1, a + n, a + n + 1], 1)]).astype(np.uint32)
    uv = np.stack([u, v], axis=-1).reshape(-1, 2).astype(np.float32)
    return positions, faces, normals, uv


def textures(size: int):
    """Base colour, metallic-roughness and normal images (uint8, size x size x 3): smooth patterns with some noise."""
    rng = np.random.default_rng(1)
    t = np.linspace(0.0, 1.0, size, dtype=np.float32)
    gu, gv = np.meshgrid(t, t)
    noise = rng.integers(0, 16, (size, size), dtype=np.uint8)
    base = np.stack([gu * 200, gv * 200, (1 - gu) * 200], axis=-1).astype(np.uint8) + noise[..., None]
    mr = np.stack([np.zeros_like(gu), 40 + gu * 180, gv * 255], axis=-1).astype(np.uint8)
    normal = np.stack([128 + 30 * np.sin(40 * gu), 128 + 30 * np.cos(40 * gv), np.full_like(gu, 230)], axis=-1).astype(np.uint8)
    return base, mr, normal


def write_files(folder: Path, triangles: int, size: int) -> dict:
    """The .glb (without and with a TANGENT attribute) and the baseline's PLY and PNG files; returns their paths."""
    import trimesh
    from PIL import Image

    from render.scene.gltf import vertex_tangents
    from tests.scene.gltf_builder import Builder

    base, mr, normal = textures(size)
    files = {"ply": []}
    builders = []
    for with_tangents in (False, True):
        b = Builder()
        mat = b.material(pbrMetallicRoughness={"baseColorTexture": {"index": b.image(base)}, "metallicRoughnessTexture": {"index": b.image(mr)}},
                         normalTexture={"index": b.image(normal)})
        builders.append((b, mat, with_tangents))
    for k in range(PARTS):
        positions, faces, normals, uv = sheet(triangles, k)
        for b, mat, with_tangents in builders:
            extra = {}
            if with_tangents:  # the file brings its tangents: the reader generates none
                extra["TANGENT"] = vertex_tangents(positions.astype(float), normals.astype(float), uv.astype(float), faces.astype(np.int64)).astype(np.float32)
            b.node(name=f"sheet{k}", mesh=b.mesh(positions, faces, material=mat, NORMAL=normals, TEXCOORD_0=uv, **extra))
        mesh = trimesh.Trimesh(positions, faces, vertex_normals=normals, process=False)
        mesh.visual = trimesh.visual.TextureVisuals(uv=np.c_[uv[:, 0], 1.0 - uv[:, 1]])  # PLY's (s, t): t up, Mitsuba flips it back
        files["ply"].append(folder / f"sheet{k}.ply")
        files["ply"][-1].write_bytes(trimesh.exchange.ply.export_ply(mesh, encoding="binary", vertex_normal=True))
    files["glb"] = builders[0][0].save(folder / "asset.glb")
    files["glb_tangents"] = builders[1][0].save(folder / "asset_tangents.glb")
    for name, img in (("base", base), ("roughness", mr[:, :, 1]), ("metallic", mr[:, :, 2]), ("normal", normal)):
        files[name] = folder / f"{name}.png"
        Image.fromarray(img).save(files[name])
    files["triangles"] = sum(len(sheet(triangles, k)[1]) for k in range(PARTS))
    return files


SENSOR_AT = {"origin": [0.0, 0.3, 3.2], "target": [0.0, 0.0, 0.0], "up": [0.0, 1.0, 0.0]}


def extras(mi, width: int, height: int) -> dict:
    return {"sensor": {"type": "perspective", "fov": 70.0, "to_world": mi.ScalarTransform4f().look_at(**SENSOR_AT),
                       "film": {"type": "hdrfilm", "width": width, "height": height, "rfilter": {"type": "box"}},
                       "sampler": {"type": "independent"}},
            "integrator": {"type": "path", "max_depth": 4},
            "light": {"type": "point", "position": [0.5, 1.0, 2.0], "intensity": {"type": "rgb", "value": [6.0, 6.0, 6.0]}}}


def load_ours(mi, files: dict, folder: Path, width: int, height: int, name: str = "glb"):
    from render.engine.scene_builder import build_dict
    from render.scene import asset_import
    from render.scene.loader import load_scene

    asset_import._cache.clear()  # cold: the file is read and decoded again
    scene_file = folder / "scene.toml"
    scene_file.write_text(f'[[objects]]\nname = "asset"\nshape = "asset"\nfile = "{files[name].name}"\n')
    t0 = time.perf_counter()
    d = build_dict(load_scene(scene_file))
    d.update(extras(mi, width, height))
    scene = mi.load_dict(d, optimize=False)
    return time.perf_counter() - t0, scene


def load_baseline(mi, files: dict, width: int, height: int):
    t0 = time.perf_counter()

    def bitmap(path, raw):
        return {"type": "bitmap", "filename": str(path), "raw": raw}

    principled = {"type": "principled", "base_color": bitmap(files["base"], False), "roughness": bitmap(files["roughness"], True),
                  "metallic": bitmap(files["metallic"], True), "specular": 0.5}
    bsdf = mi.load_dict({"type": "normalmap", "normalmap": bitmap(files["normal"], True), "bsdf": principled})
    d = {"type": "scene", **extras(mi, width, height)}
    for k, path in enumerate(files["ply"]):
        d[f"sheet{k}"] = {"type": "ply", "filename": str(path), "bsdf": bsdf}
    scene = mi.load_dict(d, optimize=False)
    return time.perf_counter() - t0, scene


def render_time(mi, scene, spp: int) -> float:
    import drjit as dr

    t0 = time.perf_counter()
    img = mi.render(scene, spp=spp, seed=1)
    dr.eval(img)
    np.asarray(img)
    return time.perf_counter() - t0


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--triangles", type=int, default=1_000_000)
    ap.add_argument("--texture", type=int, default=4096)
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--size", default="320x240")
    ap.add_argument("--spp", type=int, default=16)
    args = ap.parse_args()
    width, height = (int(v) for v in args.size.split("x"))
    from render.engine.setup import start

    mi = start("llvm_ad_rgb", 0)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        files = write_files(folder, args.triangles, args.texture)
        load_baseline(mi, files, width, height)  # warm the plugins and the file cache of both
        load_ours(mi, files, folder, width, height)
        loads = {"ours": [], "ours_with_tangents": [], "baseline": []}
        for _ in range(args.reps):
            loads["baseline"].append(load_baseline(mi, files, width, height)[0])
            loads["ours"].append(load_ours(mi, files, folder, width, height)[0])
            loads["ours_with_tangents"].append(load_ours(mi, files, folder, width, height, "glb_tangents")[0])
        scenes = {"ours": load_ours(mi, files, folder, width, height)[1], "baseline": load_baseline(mi, files, width, height)[1]}
        for s in scenes.values():
            render_time(mi, s, args.spp)  # compile
        renders = {"ours": [], "baseline": []}
        for _ in range(args.reps):
            for name, s in scenes.items():
                renders[name].append(render_time(mi, s, args.spp))
    samples = width * height * args.spp
    best = {k: min(v) for k, v in loads.items()}
    rate = {k: samples / min(v) for k, v in renders.items()}
    out = {"triangles": files["triangles"], "texture": args.texture, "size": [width, height], "spp": args.spp,
           "load_s": loads, "render_s": renders, "load_ratio": best["ours"] / best["baseline"],
           "load_ratio_with_tangents": best["ours_with_tangents"] / best["baseline"],
           "samples_per_s": rate, "render_ratio": rate["baseline"] / rate["ours"]}
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "assets.json").write_text(json.dumps(out, indent=1))
    print(f"| what | ours | Mitsuba by hand | ratio | target |\n|---|---|---|---|---|\n"
          f"| load {files['triangles']:,} triangles, 4 textures {args.texture}² | {best['ours']:.2f} s | {best['baseline']:.2f} s | "
          f"{out['load_ratio']:.2f} | ≤ 1.5 |\n"
          f"| the same, the file with its TANGENT attribute | {best['ours_with_tangents']:.2f} s | {best['baseline']:.2f} s | "
          f"{out['load_ratio_with_tangents']:.2f} | ≤ 1.5 |\n"
          f"| render {width}x{height}, {args.spp} spp | {rate['ours'] / 1e6:.2f} Msamples/s | {rate['baseline'] / 1e6:.2f} Msamples/s | "
          f"{out['render_ratio']:.3f} | ≤ 1.05 |")


if __name__ == "__main__":
    main()
