"""A ``[placement]`` with a ``[rig]``: one arrangement per frame, seen by every camera, labelled per camera.

A two-camera rig over a table top with 2 or 3 test meshes scattered on it
in every frame (``tests/placement/shapes.py``: a box, a cylinder and a
torus, PLY), 64 x 48, 3 frames, BOP and COCO written per camera.

References: BOP's format (``X_c = R X_m + t`` in mm, ``cam_K`` row-major,
masks 255 on the object) and trimesh's pure-numpy ray caster
(``trimesh.ray.ray_triangle``, not Mitsuba): each camera's ``scene_gt``
pose of each placed object applied to its BOP model, cast through the
pixel centres with that camera's ``cam_K``, must give the camera's
``mask_visib``; the world pose ``R_w2c^T [R_m2c | t_m2c - t_w2c]`` of an
object must be one for both cameras. Dr.Jit's kernel history shows that a
frame after the first compiles nothing, and frames rendered out of order
on one pool give the bytes of the in-order run.
"""

from __future__ import annotations

import json
from pathlib import Path

import drjit as dr
import numpy as np
import pytest
import trimesh
from PIL import Image

from render.cli import main
from render.dataset.plan import plan_dataset
from render.dataset.run import run_dataset
from render.dataset.worker import frame_job
from tests.helpers import write
from tests.placement.shapes import write_shapes

W, H = 64, 48
FRAMES = 3
CAMERAS = ("left", "right")
#: the second camera's turn on the rig body
TURN = np.array([[np.cos(np.radians(3.0)), 0.0, np.sin(np.radians(3.0))], [0.0, 1.0, 0.0],
                 [-np.sin(np.radians(3.0)), 0.0, np.cos(np.radians(3.0))]])


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    root = tmp_path_factory.mktemp("rig_placement")
    assets = write_shapes(root / "assets")
    write(root / "table.toml", """
        [[objects]]
        name = "table"
        shape = "box"
        size = [0.5, 0.05, 0.4]
        position = [0.0, 0.725, 0.0]
        material = { type = "diffuse", color = [0.6, 0.55, 0.5] }
        [[lights]]
        type = "point"
        position = [0.3, 1.6, 0.4]
        intensity = [3.0, 3.0, 3.0]
        [[lights]]
        type = "constant"
        radiance = [0.2, 0.2, 0.2]
        """)
    cfg = write(root / "rig.toml", f"""
        seed = 11
        [scene]
        file = "table.toml"
        [rig]
        position = [0.0, 1.15, 0.3]
        look_at = [0.0, 0.75, 0.0]
        up = [0.0, 1.0, 0.0]
        [[rig.cameras]]
        name = "left"
        width = {W}
        height = {H}
        fx = 80.0
        t_rig = [0.04, 0.0, 0.0]
        [[rig.cameras]]
        name = "right"
        width = {W}
        height = {H}
        fx = 70.0
        R_rig = {json.dumps(TURN.tolist())}  # 3 deg about y, to the last digit (orthonormal to 1e-16)
        t_rig = [-0.04, 0.0, 0.0]
        [render]
        spp = 4
        max_depth = 3
        [outputs]
        object_masks = true
        [placement]
        method = "scatter"
        support = "table"
        region = {{ min = [-0.08, 0.7, -0.06], max = [0.08, 0.8, 0.06] }}
        [[placement.groups]]
        name = "things"
        assets = {json.dumps([str(assets[n]) for n in ("box", "cylinder", "torus")])}
        count = [2, 3]
        [dataset]
        frames = {FRAMES}
        """)
    summary = run_dataset(cfg, root / "out", quiet=True)
    assert not summary.failed
    return cfg, root / "out"


def _read(folder: Path, name: str):
    return json.loads((folder / name).read_text())


def _ray_cast(out: Path, camera: str, im_id: str) -> np.ndarray:
    """Per pixel, the gt_id of ``camera``'s image hit first (-1: none), cast by trimesh from the BOP files alone."""
    K = np.asarray(_read(out, f"scene_camera_{camera}.json")[im_id]["cam_K"]).reshape(3, 3)
    u, v = np.meshgrid(np.arange(W, dtype=float), np.arange(H, dtype=float))
    rays = np.stack([u.ravel(), v.ravel(), np.ones(W * H)], axis=1) @ np.linalg.inv(K).T  # z = 1: a hit's z is its planar depth
    ids, depth = np.full(W * H, -1), np.full(W * H, np.inf)
    for gt_id, e in enumerate(_read(out, f"scene_gt_{camera}.json")[im_id]):
        m = trimesh.load(out / "models" / f"obj_{e['obj_id']:06d}.ply", process=False)
        X = m.vertices @ np.asarray(e["cam_R_m2c"]).reshape(3, 3).T + np.asarray(e["cam_t_m2c"])  # X_c = R X_m + t, mm
        caster = trimesh.ray.ray_triangle.RayMeshIntersector(trimesh.Trimesh(X, m.faces, process=False))
        _, hit, where = caster.intersects_id(np.zeros((W * H, 3)), rays, multiple_hits=True, return_locations=True)
        for r, z in zip(hit, np.reshape(where, (-1, 3))[:, 2]):
            if z < depth[r]:
                ids[r], depth[r] = gt_id, z
    return ids.reshape(H, W)


def _placed(out: Path, camera: str, im_id: str) -> dict:
    """gt_id -> name of the frame's placed objects in ``camera``'s labels (scene_gt lists objects in instance-id order)."""
    objects = _read(out, f"frames/{camera}/{int(im_id):06d}.json")["objects"]
    return {o["id"] - 1: name for name, o in objects.items() if name.startswith("things/")}


def test_each_cameras_scene_gt_reproduces_its_masks(dataset):
    _, out = dataset
    checked = 0
    for camera in CAMERAS:
        for im_id in _read(out, f"scene_gt_{camera}.json"):
            ids = _ray_cast(out, camera, im_id)
            placed = _placed(out, camera, im_id)
            assert 2 <= len(placed) <= 3
            for gt_id in placed:
                rendered = np.asarray(Image.open(out / "mask_visib" / camera / f"{int(im_id):06d}_{gt_id:06d}.png")) == 255
                ours = ids == gt_id
                # both are exact casts at the same pixel centres: only a centre within float32 rounding of an edge may differ
                if ours.sum() < 20:  # mostly hidden by another object or out of view: too few pixels for an IoU
                    assert (ours ^ rendered).sum() <= 1, (camera, im_id, gt_id)
                    continue
                iou = (ours & rendered).sum() / (ours | rendered).sum()
                assert iou >= 0.98, (camera, im_id, gt_id, iou)
                checked += 1
    assert checked >= 2 * FRAMES * 2 - 2  # nearly every object of every image had enough pixels


def _world(out: Path, camera: str, im_id: str) -> list:
    """(obj_id, R_m2w, t_m2w in mm) of each object of ``camera``'s image: its camera pose undone."""
    cam = _read(out, f"scene_camera_{camera}.json")[im_id]
    R_wc, t_wc = np.asarray(cam["cam_R_w2c"]).reshape(3, 3), np.asarray(cam["cam_t_w2c"])
    return [(e["obj_id"], R_wc.T @ np.asarray(e["cam_R_m2c"]).reshape(3, 3), R_wc.T @ (np.asarray(e["cam_t_m2c"]) - t_wc))
            for e in _read(out, f"scene_gt_{camera}.json")[im_id]]


def test_both_cameras_see_one_arrangement_per_frame(dataset):
    _, out = dataset
    arrangements = []
    for im_id in _read(out, "scene_gt_left.json"):
        left, right = (_world(out, c, im_id) for c in CAMERAS)
        assert [e[0] for e in left] == [e[0] for e in right]
        assert _placed(out, "left", im_id) == _placed(out, "right", im_id)
        for (_, Rl, tl), (_, Rr, tr) in zip(left, right):
            # one world pose composed with two camera poses in float64, written as JSON: equal far below 1 um
            np.testing.assert_allclose(Rl, Rr, atol=1e-9)
            np.testing.assert_allclose(tl, tr, atol=1e-6)
        metas = [_read(out, f"frames/{c}/{int(im_id):06d}.json") for c in CAMERAS]
        assert metas[0]["placement"] == metas[1]["placement"]
        arrangements.append([np.round(t, 3).tolist() for _, _, t in left])
    assert len(arrangements) == FRAMES and arrangements[0] != arrangements[1] != arrangements[2]  # placed anew per frame
    # the two views differ: the same objects at other pixels
    a, b = (np.asarray(Image.open(out / "frames" / c / "000000.png")) for c in CAMERAS)
    assert not np.array_equal(a, b)


def test_no_kernel_after_the_first_frame_and_any_order_gives_the_same_bytes(dataset, tmp_path):
    cfg, out = dataset
    plan = plan_dataset(cfg)
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    try:
        frame_job(plan, 0, tmp_path)
        dr.kernel_history()  # reading the history clears it
        for index in (2, 1):  # out of order: each frame re-poses a pool last posed for another frame, on both cameras
            frame_job(plan, index, tmp_path)
            kernels = [k for k in dr.kernel_history() if k["type"] == dr.KernelType.JIT]
            assert len(kernels) >= 6  # beauty, ground truth, ... of each camera were launched and recorded
            fresh = [k for k in kernels if not k["cache_hit"] or k["cache_disk"]]
            assert not fresh, (index, fresh)
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, False)
    # frames 2 then 1 on a pool last posed for another frame: the bytes of the dataset's frames rendered in order
    files = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*.png")) + sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*.exr"))
    assert len([f for f in files if f.parts[0] == "mask_visib"]) >= 2 * FRAMES * 2
    differing = [str(f) for f in files if (tmp_path / f).read_bytes() != (out / f).read_bytes()]
    assert not differing, differing


def test_render_image_of_the_rig_is_the_datasets_frame_0(dataset, tmp_path):
    cfg, out = dataset
    assert main(["image", str(cfg), "--out", str(tmp_path), "--quiet"]) == 0
    for camera in CAMERAS:
        # frame 0's seeds, scene and arrangement on each camera's pool: the same bytes
        assert (tmp_path / camera / "rig.png").read_bytes() == (out / "frames" / camera / "000000.png").read_bytes(), camera
        meta = _read(tmp_path, f"{camera}/rig.json")
        assert meta["objects"] == _read(out, f"frames/{camera}/000000.json")["objects"]
