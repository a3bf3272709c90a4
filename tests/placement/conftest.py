"""Shared set-up of the placement tests: test meshes as files, a bin and a table scene, one decomposition cache."""

from __future__ import annotations

import pytest
import trimesh

from render.scene.description import Scene
from tests.placement.shapes import bin_walls, write_shapes


@pytest.fixture(scope="session")
def asset_dir(tmp_path_factory):
    folder = tmp_path_factory.mktemp("placement_assets")
    write_shapes(folder / "assets")
    return folder


@pytest.fixture(scope="session")
def cache_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("placement_cache")


@pytest.fixture(scope="session")
def bin_scene(asset_dir):
    """A bin (floor top at y = 0.5 m, inner 0.24 m square, walls 0.15 m high) as a mesh object; its walls as separate solids."""
    walls = bin_walls(floor_y_m=0.5)
    path = asset_dir / "bin.ply"
    trimesh.util.concatenate(walls).export(path)
    scene = Scene.model_validate({"objects": [{"name": "bin", "shape": "mesh", "file": str(path)}]})
    return scene, walls


@pytest.fixture(scope="session")
def table_scene():
    """A table top: a 1.2 m x 0.9 m box, its top face at y = 0.75 m."""
    return Scene.model_validate({"objects": [{"name": "table", "shape": "box", "size": [1.2, 0.05, 0.9], "position": [0.0, 0.725, 0.0]}]})
