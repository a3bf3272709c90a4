"""Shared set-up of the placement tests: test meshes as files, a bin and a table scene, one decomposition cache."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from render.scene.description import Scene
from tests.placement.shapes import bin_walls, write_shapes

#: CoACD settings coarse enough for a test (a torus decomposes in ~2 s, not ~8 s)
COARSE = {"threshold": 0.1, "resolution": 1000, "mcts_iterations": 60, "mcts_nodes": 10, "mcts_max_depth": 2}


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


def world_mesh(placed) -> trimesh.Trimesh:
    """A placed object's render mesh in the world, read from its file by trimesh (not by the placement code)."""
    m = trimesh.load(placed.file, force="mesh", process=False)
    m.apply_transform(placed.to_world())
    return m


def penetration_m(a: trimesh.Trimesh, b: trimesh.Trimesh, samples: int = 1500, seed: int = 0) -> float:
    """How deep ``a``'s surface reaches inside the closed mesh ``b``, metres (0 when it does not).

    trimesh's signed distance (positive inside ``b``) at ``a``'s vertices and
    ``samples`` random points of its surface; only points near ``b``'s bounds are queried.
    """
    pts = np.vstack([a.vertices, trimesh.sample.sample_surface(a, samples, seed=seed)[0]])
    lo, hi = b.bounds
    near = np.all((pts > lo - 1e-3) & (pts < hi + 1e-3), axis=1)
    if not near.any():
        return 0.0
    return max(0.0, float(trimesh.proximity.signed_distance(b, pts[near]).max()))
