"""One node of an asset in its model frame (render.scene.asset_nodes) against scipy's polar decomposition."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import polar
from scipy.spatial.transform import Rotation

from render.scene.asset_data import AssetError
from render.scene.asset_import import read_asset
from render.scene.asset_nodes import mesh_nodes, node_asset, object_asset, rigid_part
from tests.scene.gltf_builder import Builder, box


def test_rigid_part_is_the_polar_rotation():
    m = np.eye(4)
    m[:3, :3] = Rotation.from_euler("xyz", [10, -40, 70], degrees=True).as_matrix() @ np.array([[2.0, 0.3, 0.0], [0.3, 0.5, 0.1], [0.0, 0.1, 1.2]])
    m[:3, 3] = [1.0, 2.0, 3.0]
    frame = rigid_part(m)
    np.testing.assert_allclose(frame[:3, :3], polar(m[:3, :3])[0], atol=1e-12)
    np.testing.assert_array_equal(frame[:3, 3], m[:3, 3])


def test_a_mirror_keeps_a_rotation():
    m = np.diag([-2.0, 1.0, 1.0, 1.0])
    frame = rigid_part(m)
    assert np.linalg.det(frame[:3, :3]) == pytest.approx(1.0)
    sym = frame[:3, :3].T @ m[:3, :3]  # the rest: symmetric, holding the reflection
    np.testing.assert_allclose(sym, sym.T, atol=1e-12)


def test_node_parts_in_the_node_frame(tmp_path):
    b = Builder()
    positions, faces = box()
    mesh = b.mesh(positions, faces)
    b.node(name="a", mesh=mesh)
    b.node(name="b", mesh=mesh, translation=[1.0, 2.0, 3.0], rotation=Rotation.from_euler("y", 90, degrees=True).as_quat().tolist())
    asset = read_asset(b.save(tmp_path / "n.glb"))
    assert mesh_nodes(asset) == ["a", "b"]
    frame, part = node_asset(asset, "b")
    np.testing.assert_allclose(part.parts[0].positions, positions, atol=1e-7)  # no scale: the node's own frame
    np.testing.assert_allclose(frame[:3, 3], [1.0, 2.0, 3.0])
    assert object_asset(tmp_path / "n.glb", "m", None) is asset
    with pytest.raises(AssetError, match="no mesh node 'c'"):
        node_asset(asset, "c")
