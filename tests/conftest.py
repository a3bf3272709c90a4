"""Shared fixtures (helpers that tests import are in tests/helpers.py)."""

from __future__ import annotations

import pytest

from tests.helpers import write

#: the scene of the ``project`` fixture: a sphere and a mesh relative to the scene file
PROJECT_SCENE = """
[[objects]]
name = "ball"
shape = "sphere"
radius = 0.5

[[objects]]
name = "tri"
shape = "mesh"
file = "meshes/triangle.obj"

[[lights]]
type = "constant"
radiance = [1.0, 1.0, 1.0]
"""
TRIANGLE_OBJ = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"


@pytest.fixture
def tmp_write(tmp_path):
    """``tmp_write("name.toml", text)`` writes a dedented file under tmp_path and returns its path."""

    def _w(name, text):
        return write(tmp_path / name, text)

    return _w


@pytest.fixture
def project(tmp_path):
    """``project(camera_toml)``: a config in tmp/configs/ using ../scenes/ball.toml (PROJECT_SCENE).

    ``project(camera, name="c.toml", scene="")``: ``camera`` holds the [camera]
    keys (and any later tables), ``scene`` tables under [scene]; returns the
    config's path. The mesh is tmp/scenes/meshes/triangle.obj.
    """
    scene = tmp_path / "scenes" / "ball.toml"
    scene.parent.mkdir()
    scene.write_text(PROJECT_SCENE)
    (scene.parent / "meshes").mkdir()
    (scene.parent / "meshes" / "triangle.obj").write_text(TRIANGLE_OBJ)
    (tmp_path / "configs").mkdir()

    def make(camera: str, name: str = "c.toml", scene: str = ""):
        path = tmp_path / "configs" / name
        path.write_text(f'[scene]\nfile = "../scenes/ball.toml"\n{scene}\n[camera]\n{camera}\n')
        return path

    return make
