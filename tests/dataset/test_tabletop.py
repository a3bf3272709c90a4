"""The tabletop dataset, placed anew in every frame: labels read back against an independent ray cast, views, bytes, kernels.

A config like ``configs/dataset_tabletop.toml`` (the shipped room and
table, scenes/tabletop.toml) with a ``[placement]`` that drops 3 or 4 of the
shipped assets onto the table in every frame (PyBullet, the frame's seed),
rendered at 64 x 48 by ``render dataset`` with ``camera.look_at`` views of
the whole placed group, writing BOP and COCO.

References: BOP's format (``X_c = R X_m + t`` in mm, ``cam_K`` row-major,
masks 255 on the object), OpenCV's pinhole model (pixel (0, 0) the centre of
the top-left pixel), trimesh's PLY reader and its pure-numpy ray caster
(``trimesh.ray.ray_triangle``, not Mitsuba) for the ground truth: every
object of ``scene_gt`` with a model, posed by its ``cam_R_m2c``,
``cam_t_m2c``, cast through the pixel centres with ``cam_K``. The pool the
worker loads once is checked against a fresh load of each frame's scene
(its placed objects as plain scene objects), and Dr.Jit's kernel history
against recompiles.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import drjit as dr
import numpy as np
import pytest
import trimesh
from PIL import Image

from render.api import render_frame
from render.dataset.placed import PARK_SCALE
from render.dataset.plan import plan_dataset
from render.dataset.worker import frame_job
from render.errors import ConfigError
from render.placement.place import place
from tests.helpers import ROOT, engine, read_exr, write
from tools.make_tabletop_scene import TABLE_TOP_M

W, H = 64, 48
FRAMES = 2
MIN_VISIBLE = 0.3
#: the shipped config's files (configs/dataset_tabletop.toml)
TARGETS = [str(ROOT / "assets" / a) for a in ("blob_000.glb", "blob_001.glb", "blob_002.glb", "mug.glb", "ring.glb")]


def _config(folder: Path, frames: int = FRAMES, extra_groups: str = "", support: str = "table", assets=None) -> Path:
    return write(folder / "ds.toml", f"""
        name = "tabletop_test"
        seed = 5
        [scene]
        file = "{ROOT / 'scenes' / 'tabletop.toml'}"
        [camera]
        width = {W}
        height = {H}
        fx = 60.0
        position = [0.0, 1.3, 0.7]  # render image's; the views replace it
        look_at = [0.0, 0.625, 0.0]
        up = [0.0, 1.0, 0.0]
        [render]
        spp = 4
        max_depth = 3
        [outputs]
        object_masks = true
        [placement]
        method = "physics"
        support = "{support}"
        region = {{ min = [-0.25, {TABLE_TOP_M + 0.03}, -0.18], max = [0.25, {TABLE_TOP_M + 0.38}, 0.18] }}
        [placement.decomposition]  # the shipped config's: one cache for both
        threshold = 0.1
        resolution = 500
        preprocess_resolution = 30
        mcts_iterations = 20
        mcts_nodes = 10
        mcts_max_depth = 2
        [[placement.groups]]
        name = "targets"
        assets = {json.dumps(TARGETS if assets is None else assets)}
        count = [3, 4]
        {extra_groups}
        [dataset]
        frames = {frames}
        [dataset.vary]
        "camera.look_at" = {{ object = "targets/*", pick = "all", distance_m = [0.6, 0.7], elevation_deg = [45.0, 70.0], min_visible_fraction = {MIN_VISIBLE}, tries = 40 }}
        "scene.lights.key.position" = {{ sphere_cap = {{ centre = [0.0, 0.625, 0.0], radius_m = [1.0, 1.5], polar_max_deg = 50.0 }} }}
        "scene.lights.key.temperature_k" = {{ uniform = [2700.0, 7500.0] }}
        """)


def _cli(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "render.cli", *map(str, args)], capture_output=True, text=True, timeout=timeout,
                          env={**os.environ, "PYTHONPATH": str(ROOT)})


def _run(config: Path, out: Path, workers: int) -> Path:
    p = _cli("dataset", config, "--out", out, "--workers", workers)
    assert p.returncode == 0, p.stderr
    return out


@pytest.fixture(scope="module")
def tabletop(tmp_path_factory):
    folder = tmp_path_factory.mktemp("tabletop")
    config = _config(folder)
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
        for r, z in zip(rows[hit], np.reshape(where, (-1, 3))[:, 2]):  # no hit: trimesh's empty locations are 1-D
            if z < depth[r]:
                ids[r], depth[r] = gt_id, z
    return ids.reshape(H, W), depth.reshape(H, W)


def _targets(out: Path, im_id: str) -> dict:
    """gt_id -> name of the frame's placed objects (scene_gt lists the frame's objects in instance-id order)."""
    objects = _read(out, f"frames/{int(im_id):06d}.json")["objects"]
    return {o["id"] - 1: name for name, o in objects.items() if name.startswith("targets/")}


def test_scene_gt_poses_reproduce_masks_and_depth(tabletop):
    _, out = tabletop
    gt = _read(out, "scene_gt.json")
    checked = 0
    for im_id in gt:
        ids, depth = _ray_cast(out, im_id)
        Z = read_exr(out / "frames" / f"{int(im_id):06d}.exr")["Z"] * 1000.0  # m -> mm
        targets = _targets(out, im_id)
        assert 3 <= len(targets) <= 4 and len(gt[im_id]) == 6 + len(targets)  # the room's 6 objects and this frame's placed ones
        for gt_id in targets:
            rendered = np.asarray(Image.open(out / "mask_visib" / f"{int(im_id):06d}_{gt_id:06d}.png")) == 255
            ours = ids == gt_id
            assert ours.sum() >= 20, (im_id, gt_id, ours.sum())  # the IoU is over enough pixels to mean something
            # both are exact casts at the same pixel centres: only a centre within float32 rounding of an edge may differ
            iou = (ours & rendered).sum() / (ours | rendered).sum()
            assert iou >= 0.98, (im_id, gt_id, iou)
            both = ours & rendered
            # planar depth of the same ray: float32 in the renderer, the PLY's mm coordinates to 1e-4 mm or so
            assert np.median(np.abs(Z[both] - depth[both])) < 1.0, (im_id, gt_id)
            checked += 1
    assert checked >= FRAMES * 3


def test_every_view_meets_its_visibility_and_records_the_placement(tabletop):
    _, out = tabletop
    for im_id in _read(out, "scene_gt.json"):
        meta = _read(out, f"frames/{int(im_id):06d}.json")
        view, report = meta["dataset"]["view"], meta["placement"]
        assert report["method"] == "physics" and report["settled"] and not report["fallen"]
        targets = _targets(out, im_id)
        assert view["met"] and sorted(view["targets"]) == sorted(targets.values())
        for gt_id, name in targets.items():
            assert meta["objects"][name]["asset"]["file"] in TARGETS
            visib = np.asarray(Image.open(out / "mask_visib" / f"{int(im_id):06d}_{gt_id:06d}.png")) == 255
            amodal = np.asarray(Image.open(out / "mask" / f"{int(im_id):06d}_{gt_id:06d}.png")) == 255
            assert visib.sum() / amodal.sum() >= MIN_VISIBLE, (im_id, gt_id)
    # one BOP model per asset file the placement may place (and the table's), numbered by the sorted files
    info = _read(out, "models/models_info.json")
    assert len(info) >= len(TARGETS) + 1


def test_same_seed_two_workers_same_bytes(tabletop, tmp_path):
    config, out = tabletop
    two = _run(config, tmp_path / "two", 2)
    files = sorted(p.relative_to(out) for p in out.rglob("*") if p.is_file() and p.suffix in (".png", ".exr", ".json") and p.name != "dataset.json")
    assert len([f for f in files if f.parent.name == "mask_visib"]) >= FRAMES * 9 and (Path("scene_gt.json") in files)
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


def jit_kernels():
    return [k for k in dr.kernel_history() if k["type"] == dr.KernelType.JIT]


def test_frames_differ_no_kernel_after_the_first_and_the_pool_is_a_fresh_load(tmp_path):
    """Three frames on one worker's pool, a distractor among the objects: new arrangements, no new kernel, a fresh load's labels;
    ``render image`` of the config renders frame 0's arrangement."""
    from render.dataset import worker

    clutter = f'[[placement.groups]]\nname = "clutter"\nassets = ["{ROOT / "assets" / "mug.glb"}"]\ncount = [1, 1]\nlabel = false'
    plan = plan_dataset(_config(tmp_path, frames=3, extra_groups=clutter))
    # 4 copies of each target file (repeat, count's hi), 1 of the clutter's, all loaded parked
    assert len(plan.placement.slots) == 4 * len(TARGETS) + 1
    out = tmp_path / "out"
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    try:
        frame_job(plan, 0, out)
        jit_kernels()  # reading the history clears it
        for index in (2, 1):  # out of order: each frame re-poses a pool last posed for another frame
            frame_job(plan, index, out)
            kernels = jit_kernels()
            assert len(kernels) >= 3  # beauty, ground truth, ... were launched and recorded
            fresh = [k for k in kernels if not k["cache_hit"] or k["cache_disk"]]
            assert not fresh, (index, fresh)
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, False)
    metas = [json.loads((out / "frames" / f"{i:06d}.json").read_text()) for i in range(3)]
    poses = [{n: (o["asset"]["file"], np.round(o["t_m2c"], 6).tolist()) for n, o in m["objects"].items() if n.startswith("targets/")} for m in metas]
    assert poses[0] != poses[1] != poses[2]
    assert all(not any(n.startswith("clutter/") for n in m["objects"]) for m in metas)  # a distractor has no label

    # the pool as frame 1 left it (rendered last) against a fresh load of frame 1's scene, the distractor as an object of its own
    pool = worker._state.pipelines[0].engine
    gt = pool.ground_truth()
    _, loaded = plan.frame(1)
    arr = place(plan.placement.plan, plan.seed, 1)
    placed = [o.scene_object() for o in arr.objects]
    labelled = [o for o, p in zip(placed, arr.objects) if p.label]
    distractor_ids = set(range(len(loaded.scene.objects) + len(labelled) + 1, len(loaded.scene.objects) + len(placed) + 1))
    from render.scene.description import Object

    scene = loaded.scene.model_copy(update={"objects": [*loaded.scene.objects, *map(Object.model_validate, labelled),
                                                         *(Object.model_validate(o) for o, p in zip(placed, arr.objects) if not p.label)]})
    loaded = loaded.with_scene(scene).with_camera(pool.camera)  # the view frame 1 chose
    ref_engine = engine(loaded)
    ref = ref_engine.ground_truth()
    seen = np.isin(ref["id"], list(distractor_ids))
    assert seen.sum() > 0  # the distractor is in sight, and labelled background by the pool
    expected = np.where(seen, 0, ref["id"])
    same = gt["id"] == expected
    assert same.mean() > 0.998, same.mean()  # a differing id needs a pixel centre within float32 rounding of an edge
    both = same & np.isfinite(ref["Z"])
    np.testing.assert_allclose(gt["Z"][both], ref["Z"][both], rtol=1e-5)
    # render image of the config: frame 0 of the same placement (from the [camera] pose), the same objects where frame 0 has them
    image = render_frame(tmp_path / "ds.toml").metadata
    assert image["placement"] == metas[0]["placement"]

    def world(meta):
        R, t = np.asarray(meta["camera"]["R"]), np.asarray(meta["camera"]["t"])
        return {n: (o["asset"]["file"], R.T @ (np.asarray(o["t_m2c"]) - t)) for n, o in meta["objects"].items() if n.startswith("targets/")}

    ours, theirs = world(image), world(metas[0])
    assert ours.keys() == theirs.keys()
    for name, (file, p) in ours.items():
        assert file == theirs[name][0] and np.allclose(p, theirs[name][1], atol=1e-9), name
    # the parked copies (scaled by PARK_SCALE inside the table top) do not grow the scene's bounds
    assert PARK_SCALE <= 1e-6 and len(plan.placement.slots) > len(arr.objects)
    for a, b in ((pool.scene.bbox().min, ref_engine.scene.bbox().min), (pool.scene.bbox().max, ref_engine.scene.bbox().max)):
        np.testing.assert_allclose(np.array(a), np.array(b), atol=1e-6)


def test_bad_placement_is_one_line_and_writes_nothing(tmp_path):
    config = _config(tmp_path, support="chair")
    p = _cli("dataset", config, "--out", tmp_path / "out", timeout=120)
    assert p.returncode == 2 and not (tmp_path / "out").exists(), p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"{config}: placement.support: no object named 'chair' in the scene"), lines
    with pytest.raises(ConfigError) as e:
        plan_dataset(_config(tmp_path, assets=str(tmp_path / "nothing" / "*.glb")))
    assert e.value.lines == [f"{config}: placement.groups[0].assets: matches no file ('{tmp_path / 'nothing' / '*.glb'}')"]
