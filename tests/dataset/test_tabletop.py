"""The tabletop dataset's labels, read back from its files, against an independent ray cast; its views; its determinism.

Four shipped assets (tools/make_tabletop_scene.py's list, but the domino and
the block, too small at this size) are placed on the
shipped table by ``render.placement`` called directly (``method =
"scatter"``: collision-free upright poses on the table top, no convex
decomposition to wait for), in another process, and written into a scene
file; ``render dataset`` renders two frames of it at 64 x 48 under
randomised lights with ``camera.look_at`` views of the whole placed group,
writing BOP and COCO.

References: BOP's format (``X_c = R X_m + t`` in mm, ``cam_K`` row-major,
masks 255 on the object), OpenCV's pinhole model (pixel (0, 0) the centre of
the top-left pixel), trimesh's PLY reader and its pure-numpy ray caster
(``trimesh.ray.ray_triangle``, not Mitsuba) for the ground truth: every
object of ``scene_gt`` with a model, posed by its ``cam_R_m2c``,
``cam_t_m2c``, cast through the pixel centres with ``cam_K``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh
from PIL import Image

from tests.helpers import ROOT, read_exr, write

W, H = 64, 48
FRAMES = 2
MIN_VISIBLE = 0.3

#: written in a fresh process: the arrangement is the seed's on any process
PLACE = f"""
import sys, tomli_w
from pathlib import Path
sys.path.insert(0, {str(ROOT)!r})
from render.placement.place import load_placement, place
from render.scene.loader import load_scene
from tools.make_tabletop_scene import TABLE_TOP_M, TABLETOP_ASSETS
folder = Path(sys.argv[1])
SMALL = ("domino.glb", "jenga_block.glb")  # a few pixels each at 64 x 48: too few for an IoU to say much
base = {{"objects": [{{"name": "floor", "shape": "rectangle", "size": [4.0, 4.0], "rotation_deg": [-90.0, 0.0, 0.0]}},
                     {{"name": "table", "shape": "asset", "file": {str(ROOT / 'assets' / 'table.glb')!r}}}],
        "lights": [{{"name": "key", "type": "point", "position": [0.5, 1.8, 0.6], "intensity": [4.0, 4.0, 4.0], "temperature_k": 4500.0}},
                   {{"type": "constant", "radiance": [0.2, 0.2, 0.2]}}]}}
(folder / "empty.toml").write_text(tomli_w.dumps(base))
table = {{"method": "scatter", "support": "table",
          "region": {{"min": [-0.14, TABLE_TOP_M - 0.01, -0.1], "max": [0.14, TABLE_TOP_M + 0.01, 0.1]}},
          "groups": [{{"name": "targets", "assets": [{str(ROOT / 'assets')!r} + "/" + a for a in TABLETOP_ASSETS if a not in SMALL], "count": [4, 4]}}]}}
arr = place(load_placement(table, folder / "config.toml", load_scene(folder / "empty.toml")), 3, 0)
base["objects"] += [o.scene_object() for o in arr.objects]
sys.stdout.write(tomli_w.dumps(base))
"""


def _placed_scene(folder: Path) -> str:
    folder.mkdir(parents=True, exist_ok=True)
    p = subprocess.run([sys.executable, "-c", PLACE, str(folder)], capture_output=True, text=True, timeout=120,
                       env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert p.returncode == 0, p.stderr
    return p.stdout


def _config(folder: Path, scene_text: str) -> Path:
    write(folder / "scene.toml", scene_text)
    return write(folder / "ds.toml", f"""
        name = "tabletop_test"
        seed = 5
        [scene]
        file = "scene.toml"
        [camera]
        width = {W}
        height = {H}
        fx = 60.0
        up = [0.0, 1.0, 0.0]
        [render]
        spp = 4
        max_depth = 3
        [outputs]
        object_masks = true
        [dataset]
        frames = {FRAMES}
        [dataset.vary]
        "camera.look_at" = {{ object = "targets/*", pick = "all", distance_m = [0.4, 0.5], elevation_deg = [40.0, 70.0], min_visible_fraction = {MIN_VISIBLE}, tries = 40 }}
        "scene.lights.key.position" = {{ sphere_cap = {{ centre = [0.0, 0.625, 0.0], radius_m = [1.0, 1.5], polar_max_deg = 50.0 }} }}
        "scene.lights.key.temperature_k" = {{ uniform = [2700.0, 7500.0] }}
        """)


def _run(config: Path, out: Path, workers: int) -> Path:
    p = subprocess.run([sys.executable, "-m", "render.cli", "dataset", str(config), "--out", str(out), "--workers", str(workers)],
                       capture_output=True, text=True, timeout=300, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert p.returncode == 0, p.stderr
    return out


@pytest.fixture(scope="module")
def tabletop(tmp_path_factory):
    folder = tmp_path_factory.mktemp("tabletop")
    config = _config(folder, _placed_scene(folder / "place"))
    return config, _run(config, folder / "one", 1)


def _read(folder: Path, name: str):
    return json.loads((folder / name).read_text())


def _ray_cast(folder: Path, im_id: str):
    """Per pixel, the gt_id hit first (-1: none) and its planar depth Z (mm), cast by trimesh from the BOP files alone."""
    K = np.asarray(_read(folder, "scene_camera.json")[im_id]["cam_K"]).reshape(3, 3)
    u, v = np.meshgrid(np.arange(W, dtype=float), np.arange(H, dtype=float))
    rays = np.stack([u.ravel(), v.ravel(), np.ones(W * H)], axis=1) @ np.linalg.inv(K).T  # z = 1: a hit's z is its planar depth
    ids, depth = np.full(W * H, -1), np.full(W * H, np.inf)
    for gt_id, e in enumerate(_read(folder, "scene_gt.json")[im_id]):
        model = folder / "models" / f"obj_{e['obj_id']:06d}.ply"
        if not model.exists():
            continue
        m = trimesh.load(model, process=False)
        X = m.vertices @ np.asarray(e["cam_R_m2c"]).reshape(3, 3).T + np.asarray(e["cam_t_m2c"])  # X_c = R X_m + t, mm
        rows = np.arange(W * H)
        if np.all(X[:, 2] > 0):  # wholly in front: only the pixels of its projected box can see it (keeps the cast quick)
            p = X[:, :2] / X[:, 2:] @ K[:2, :2].T + K[:2, 2]
            lo, hi = np.floor(p.min(0)) - 1, np.ceil(p.max(0)) + 1
            rows = rows[(u.ravel() >= lo[0]) & (u.ravel() <= hi[0]) & (v.ravel() >= lo[1]) & (v.ravel() <= hi[1])]
        caster = trimesh.ray.ray_triangle.RayMeshIntersector(trimesh.Trimesh(X, m.faces, process=False))
        _, hit, where = caster.intersects_id(np.zeros((len(rows), 3)), rays[rows], multiple_hits=True, return_locations=True)
        for r, z in zip(rows[hit], where[:, 2]):
            if z < depth[r]:
                ids[r], depth[r] = gt_id, z
    return ids.reshape(H, W), depth.reshape(H, W)


def test_scene_gt_poses_reproduce_masks_and_depth(tabletop):
    _, out = tabletop
    gt = _read(out, "scene_gt.json")
    names = {c["id"]: c["name"] for c in _read(out, "coco_instances.json")["categories"]}
    checked = 0
    for im_id in gt:
        ids, depth = _ray_cast(out, im_id)
        Z = read_exr(out / "frames" / f"{int(im_id):06d}.exr")["Z"] * 1000.0  # m -> mm
        for gt_id in range(len(gt[im_id])):
            if not names[gt_id + 1].startswith("targets/"):
                continue
            rendered = np.asarray(Image.open(out / "mask_visib" / f"{int(im_id):06d}_{gt_id:06d}.png")) == 255
            ours = ids == gt_id
            assert ours.sum() >= 30, (im_id, gt_id, ours.sum())  # the IoU is over enough pixels to mean something
            # both are exact casts at the same pixel centres: only a centre within float32 rounding of an edge may differ
            iou = (ours & rendered).sum() / (ours | rendered).sum()
            assert iou >= 0.98, (im_id, gt_id, iou)
            both = ours & rendered
            # planar depth of the same ray: float32 in the renderer, the PLY's mm coordinates to 1e-4 mm or so
            assert np.median(np.abs(Z[both] - depth[both])) < 1.0, (im_id, gt_id)
            checked += 1
    assert checked == FRAMES * 4


def test_every_view_meets_its_visibility_on_the_written_masks(tabletop):
    _, out = tabletop
    gt = _read(out, "scene_gt.json")
    names = {c["id"]: c["name"] for c in _read(out, "coco_instances.json")["categories"]}
    for im_id in gt:
        view = _read(out, f"frames/{int(im_id):06d}.json")["dataset"]["view"]
        assert view["met"] and sorted(view["targets"]) == sorted(n for n in names.values() if n.startswith("targets/"))
        for gt_id in range(len(gt[im_id])):
            if names[gt_id + 1].startswith("targets/"):
                visib = np.asarray(Image.open(out / "mask_visib" / f"{int(im_id):06d}_{gt_id:06d}.png")) == 255
                amodal = np.asarray(Image.open(out / "mask" / f"{int(im_id):06d}_{gt_id:06d}.png")) == 255
                assert visib.sum() / amodal.sum() >= MIN_VISIBLE, (im_id, gt_id)


def test_same_seed_two_runs_two_workers_same_bytes(tabletop, tmp_path):
    config, out = tabletop
    again = _placed_scene(tmp_path / "place")
    assert again == (config.parent / "scene.toml").read_text()  # the placement, drawn again in another process
    two = _run(config, tmp_path / "two", 2)
    files = sorted(p.relative_to(out) for p in out.rglob("*") if p.is_file() and p.suffix in (".png", ".exr", ".json") and p.name != "dataset.json")
    assert len([f for f in files if f.parent.name == "mask_visib"]) >= FRAMES * 4 and (Path("scene_gt.json") in files)
    differing = [str(f) for f in files if (out / f).read_bytes() != (two / f).read_bytes()]
    # a frame's JSON records how many render threads its process had (one worker: both cores, two: one each)
    assert all(f.startswith("frames/") and f.endswith(".json") for f in differing), differing
    for f in differing:
        a, b = (_read(folder, f) for folder in (out, two))
        assert _without(a, "threads_used") == _without(b, "threads_used") and a != b, f


def _without(d, key: str):
    """``d`` (nested dicts and lists) without ``key`` anywhere."""
    if isinstance(d, dict):
        return {k: _without(v, key) for k, v in d.items() if k != key}
    return [_without(v, key) for v in d] if isinstance(d, list) else d
