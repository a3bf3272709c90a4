"""A BOP model folder as scene assets, end to end: its obj_ids in the BOP export, mm -> m, poses that reproduce the masks.

References: the BOP toolkit's format (``docs/bop_datasets_format.md``:
``X_c = R X_m + t`` in mm, ``cam_K`` row-major, masks 255 on the object),
OpenCV's pinhole projection (pixel (0, 0) the centre of the top-left pixel),
trimesh's PLY reader for the models; the masks are rasterised here at the
pixel centres from the exported poses, with the test's own
point-in-triangle test, without our code.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh
from PIL import Image

from render.dataset.run import run_dataset
from tests.helpers import write

#: obj_id -> model (mm): a box and an off-centre icosphere (the model frame is not the mesh's centre)
MODELS = {1: trimesh.creation.box(extents=[60.0, 40.0, 30.0]),
          5: trimesh.creation.icosphere(subdivisions=1, radius=25.0)}
MODELS[5].vertices += [10.0, -5.0, 8.0]
#: name, obj_id, position (m), rotation_deg; two copies of obj 5: one asset file, one obj_id
PLACED = [("box", 1, [-0.08, 0.0, 0.0], [20.0, 35.0, 0.0]), ("ball_a", 5, [0.07, 0.03, 0.02], [0.0, 0.0, 40.0]),
          ("ball_b", 5, [0.02, -0.06, -0.05], [70.0, 10.0, 0.0])]
W, H = 96, 72


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    folder = tmp_path_factory.mktemp("bop_assets")
    (folder / "models").mkdir()
    info = {}
    for obj_id, mesh in MODELS.items():
        (folder / "models" / f"obj_{obj_id:06d}.ply").write_bytes(trimesh.exchange.ply.export_ply(mesh, vertex_normal=True))
        lo, size = mesh.bounds[0], mesh.extents
        info[str(obj_id)] = {"diameter": float(np.max(np.linalg.norm(mesh.vertices[:, None] - mesh.vertices[None], axis=2))),
                             **{f"min_{a}": float(lo[k]) for k, a in enumerate("xyz")},
                             **{f"size_{a}": float(size[k]) for k, a in enumerate("xyz")}}
    (folder / "models" / "models_info.json").write_text(json.dumps(info))
    scene = "".join(f'[[objects]]\nname = "{name}"\nshape = "asset"\nfile = "models/obj_{obj_id:06d}.ply"\nunits = "mm"\n'
                    f"position = {position}\nrotation_deg = {rotation}\n\n" for name, obj_id, position, rotation in PLACED)
    write(folder / "scene.toml", scene + '[[lights]]\ntype = "constant"\nradiance = [1.0, 1.0, 1.0]\n')
    config = write(folder / "ds.toml", f"""
        name = "bop"
        seed = 1
        [scene]
        file = "scene.toml"
        [camera]
        width = {W}
        height = {H}
        fx = 150.0
        fy = 142.0
        cx = 47.3
        cy = 35.6
        position = [0.05, 0.12, 0.34]
        look_at = [0.0, 0.0, 0.0]
        [render]
        spp = 1
        max_depth = 2
        threads = 1
        [outputs]
        raw = false
        object_masks = true
        [dataset]
        frames = 2
        [dataset.vary]
        "camera.position" = {{ orbit = {{ target = [0.0, 0.0, 0.0], radius = [0.34, 0.38], azimuth_deg = [-40.0, 40.0], elevation_deg = [10.0, 40.0] }} }}
        """)
    summary = run_dataset(config, folder / "out", quiet=True)
    assert not summary.failed and summary.rendered == 2
    return folder / "out"


def _rasterise(points_2d: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Pixels whose centre lies in a projected triangle (the mask a pixel-centre ray cast gives)."""
    ys, xs = np.mgrid[0:H, 0:W]
    centres = np.stack([xs.ravel(), ys.ravel()], axis=1).astype(float)
    inside = np.zeros(H * W, bool)
    for a, b, c in points_2d[faces]:
        d = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
        if d == 0:
            continue
        w1 = ((centres[:, 0] - a[0]) * (c[1] - a[1]) - (centres[:, 1] - a[1]) * (c[0] - a[0])) / d
        w2 = ((b[0] - a[0]) * (centres[:, 1] - a[1]) - (b[1] - a[1]) * (centres[:, 0] - a[0])) / d
        inside |= (w1 >= 0) & (w2 >= 0) & (w1 + w2 <= 1)
    return inside.reshape(H, W)


def test_obj_ids_are_the_bop_ids(dataset):
    gt = json.loads((dataset / "scene_gt.json").read_text())
    for entries in gt.values():
        assert [e["obj_id"] for e in entries] == [obj_id for _, obj_id, _, _ in PLACED]
    info = json.loads((dataset / "models" / "models_info.json").read_text())
    assert sorted(info) == ["1", "5"]  # one model per asset file, under its own id
    for obj_id, mesh in MODELS.items():
        exported = trimesh.load(dataset / "models" / f"obj_{obj_id:06d}.ply", process=False)
        # mm -> m on reading, m -> mm on export: the float32 model's coordinates back to float64 rounding
        np.testing.assert_allclose(exported.vertices, mesh.vertices, atol=1e-5 * np.abs(mesh.vertices).max())
        assert info[str(obj_id)]["size_x"] == pytest.approx(mesh.extents[0], rel=1e-6)


def test_scene_gt_poses_reproduce_the_masks(dataset):
    gt = json.loads((dataset / "scene_gt.json").read_text())
    cameras = json.loads((dataset / "scene_camera.json").read_text())
    ious = []
    for im_id, entries in gt.items():
        K = np.asarray(cameras[im_id]["cam_K"]).reshape(3, 3)
        for gt_id, e in enumerate(entries):
            mesh = MODELS[e["obj_id"]]
            X_c = mesh.vertices @ np.asarray(e["cam_R_m2c"]).reshape(3, 3).T + np.asarray(e["cam_t_m2c"])  # mm
            uvw = X_c @ K.T
            ours = _rasterise(uvw[:, :2] / uvw[:, 2:], mesh.faces)
            rendered = np.asarray(Image.open(dataset / "mask" / f"{int(im_id):06d}_{gt_id:06d}.png")) == 255
            assert ours.sum() > 200  # each object covers a few hundred pixels: the IoU is a real test
            ious.append((ours & rendered).sum() / (ours | rendered).sum())
    # the masks come from ray casts at the same pixel centres: only centres on a triangle's edge may differ
    # (float32 in the renderer), so the IoU is 1 up to a few boundary pixels
    assert min(ious) >= 0.98, ious
