"""BOP model folders (render.scene.bop_models).

Reference: the BOP toolkit's model format (``docs/bop_datasets_format.md``:
``models/obj_NNNNNN.ply`` in mm, ``models_info.json`` with ``diameter``,
``min_*`` and ``size_*``); the info here is computed by trimesh and scipy
from the meshes written, independently of the reader.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh
from scipy.spatial.distance import pdist

from render.scene.asset_data import AssetError
from render.scene.bop_models import read_bop_models


def _info(mesh: trimesh.Trimesh) -> dict:
    lo, size = mesh.bounds[0], mesh.extents
    return {"diameter": float(pdist(mesh.vertices).max()), "min_x": lo[0], "min_y": lo[1], "min_z": lo[2],
            "size_x": size[0], "size_y": size[1], "size_z": size[2]}


def _folder(tmp_path, info_edit=None):
    models = tmp_path / "models"
    models.mkdir()
    meshes = {1: trimesh.creation.box(extents=[40.0, 20.0, 10.0]),  # mm
              5: trimesh.creation.icosphere(subdivisions=1, radius=25.0)}
    meshes[5].vertices += [100.0, 0.0, -3.0]
    info = {}
    for obj_id, mesh in meshes.items():
        (models / f"obj_{obj_id:06d}.ply").write_bytes(trimesh.exchange.ply.export_ply(mesh, vertex_normal=True))
        info[str(obj_id)] = {k: float(v) for k, v in _info(mesh).items()}
    if info_edit:
        info_edit(info)
    (models / "models_info.json").write_text(json.dumps(info))
    return tmp_path, meshes, info


def test_folder_loads_with_its_ids_in_metres(tmp_path):
    root, meshes, info = _folder(tmp_path)
    assets = read_bop_models(root)  # the dataset folder: its models/ is found
    assert list(assets) == [1, 5]
    for obj_id, asset in assets.items():
        assert asset.bop_obj_id == obj_id and asset.units == "mm"
        entry = info[str(obj_id)]
        lo, size = asset.bounds()[0], np.ptp(asset.bounds(), axis=0)
        # the PLY stores float32 mm; the info was computed from the float64 mesh: float32 rounding of the coordinates
        tol = 1e-3 * np.spacing(np.float32(np.abs(meshes[obj_id].vertices).max())) * 2
        np.testing.assert_allclose(lo, [entry[k] * 1e-3 for k in ("min_x", "min_y", "min_z")], atol=tol)
        np.testing.assert_allclose(size, [entry[k] * 1e-3 for k in ("size_x", "size_y", "size_z")], atol=2 * tol)
    assert read_bop_models(root / "models").keys() == assets.keys()


def test_folder_without_info(tmp_path):
    root, _, _ = _folder(tmp_path)
    (root / "models" / "models_info.json").unlink()
    assert list(read_bop_models(root / "models")) == [1, 5]


@pytest.mark.parametrize("edit, message", [
    (lambda info: info.update({"7": info["5"]}), "models_info.json lists obj_id 7 with no obj_NNNNNN.ply file"),
    (lambda info: info.pop("5"), "obj_000005.ply: not in models_info.json"),
    (lambda info: info["1"].update({"size_x": 0.04}), "models_info.json: obj_id 1: size_x = 0.04 mm, but obj_000001.ply's is 40 mm"),
    (lambda info: info["5"].pop("diameter"), "models_info.json: obj_id 5: 'diameter' is missing or not a number"),
])
def test_info_that_does_not_describe_the_folder(tmp_path, edit, message):
    root, _, _ = _folder(tmp_path, edit)
    with pytest.raises(AssetError) as e:
        read_bop_models(root)
    assert str(e.value) == message


def test_bad_folders(tmp_path):
    with pytest.raises(AssetError, match="no BOP model"):
        read_bop_models(tmp_path)
    root, _, _ = _folder(tmp_path)
    (root / "models" / "obj_1.ply").write_bytes((root / "models" / "obj_000001.ply").read_bytes())
    with pytest.raises(AssetError, match="are both obj_id 1"):
        read_bop_models(root)
    (root / "models" / "obj_1.ply").unlink()
    (root / "models" / "obj_000005.ply").write_bytes((root / "models" / "obj_000005.ply").read_bytes()[:-7])
    with pytest.raises(AssetError, match="^obj_000005.ply: truncated"):
        read_bop_models(root)
