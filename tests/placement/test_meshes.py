"""The meshes placement collides: asset files as the renderer reads them, supports as the renderer draws them, the vertical ray."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from render.errors import ConfigError
from render.placement.meshes import Mesh, ray_down, read_mesh, support_mesh
from render.scene.description import Scene
from tests.placement.shapes import shapes


def test_read_mesh_is_trimesh_reading(asset_dir):
    """The renderer's reader gives the triangles trimesh reads from the same PLY (float32 in the file), and applies units."""
    file = asset_dir / "assets" / "torus.ply"
    ref = trimesh.load(file, force="mesh", process=False)
    m = read_mesh(file, "m", "x")
    assert np.array_equal(m.faces, ref.faces) and np.allclose(m.vertices, ref.vertices, rtol=0, atol=1e-7)
    assert np.allclose(read_mesh(file, "mm", "x").vertices, m.vertices * 1e-3, rtol=1e-12, atol=0)


def test_an_unreadable_file_is_one_line(tmp_path):
    bad = tmp_path / "x.stl"
    bad.write_text("solid")
    with pytest.raises(ConfigError) as e:
        read_mesh(bad, "m", "c.toml: placement.groups[0].assets")
    assert len(e.value.lines) == 1 and e.value.lines[0].startswith(f"c.toml: placement.groups[0].assets: '{bad}': ")


def objects(*tables):
    return Scene.model_validate({"objects": list(tables)}).objects


@pytest.mark.parametrize("table, top, extent", [
    ({"shape": "box", "size": [1.0, 0.1, 0.5], "position": [0, 0.7, 0]}, 0.75, [1.0, 0.5]),
    ({"shape": "rectangle", "size": [1.0, 0.5], "position": [0, 0.3, 0], "rotation_deg": [-90, 0, 0]}, 0.3, [1.0, 0.5]),
    ({"shape": "disk", "radius": 0.4, "position": [0, 0.2, 0], "rotation_deg": [-90, 0, 0]}, 0.2, [0.8, 0.8]),
    ({"shape": "cylinder", "radius": 0.2, "length": 0.5, "rotation_deg": [-90, 0, 0]}, 0.5, [0.4, 0.4]),
    ({"shape": "sphere", "radius": 0.3, "position": [0, 1.0, 0]}, 1.3, [0.6, 0.6]),
    ({"shape": "box", "size": [0.5, 0.1, 0.5], "scale": [2.0, 1.0, 1.0]}, 0.05, [1.0, 0.5]),
])
def test_support_is_the_drawn_shape(table, top, extent):
    """World bounds of each support: its top (world y) and its footprint (x, z), from the shape's own definition."""
    (obj,) = objects({"name": "s", **table})
    m = support_mesh(obj, "x")
    lo, hi = m.vertices.min(axis=0), m.vertices.max(axis=0)
    assert hi[1] == pytest.approx(top, abs=1e-12)
    assert (hi - lo)[[0, 2]] == pytest.approx(extent, rel=1e-4)  # 256 segments: cos(pi/256) = 1 - 7.5e-5


def test_boards_are_refused():
    (obj,) = objects({"name": "b", "shape": "chessboard", "inner_corners": [4, 3], "square_m": 0.03})
    with pytest.raises(ConfigError, match="a chessboard cannot be a support"):
        support_mesh(obj, "c.toml: placement.support")


def test_ray_down_is_trimesh_ray():
    """Heights and normals of the first hit below 200 random points over a torus, against trimesh's ray caster."""
    tm = shapes()["torus"]
    tm.apply_transform(trimesh.transformations.rotation_matrix(0.4, [1, 0, 0]))
    mesh = Mesh(np.asarray(tm.vertices, float), np.asarray(tm.faces, np.int64))
    rng = np.random.default_rng(0)
    origins = np.c_[rng.uniform(-0.06, 0.06, 200), np.full(200, 1.0), rng.uniform(-0.06, 0.06, 200)]
    locations, index_ray, index_tri = tm.ray.intersects_location(origins, np.tile([0, -1.0, 0], (200, 1)), multiple_hits=True)
    hits = 0
    for k, o in enumerate(origins):
        ours = ray_down(mesh, o)
        theirs = locations[index_ray == k]
        if len(theirs) == 0:
            assert ours is None
            continue
        hits += 1
        top = int(np.argmax(theirs[:, 1]))
        assert ours[0] == pytest.approx(theirs[top, 1], abs=1e-9)
        n = tm.face_normals[index_tri[index_ray == k][top]]
        assert np.allclose(ours[1], n if n[1] >= 0 else -n, atol=1e-9)
    assert 50 < hits < 200  # some rays miss through the hole and around the ring


def test_rotations():
    """Uniform rotations: proper (det +1) and their mean is zero (E[R] = 0 for the Haar measure); align_y takes +y to n."""
    from render.placement.rotations import align_y, random_rotation, turn_y

    rng = np.random.default_rng(1)
    rs = np.array([random_rotation(rng) for _ in range(4000)])
    assert np.allclose(np.linalg.det(rs), 1.0, atol=1e-12)
    assert np.abs(rs.mean(axis=0)).max() < 4 * np.sqrt(1 / 3 / 4000)  # each entry has variance 1/3: 4 sigma
    for n in ([0.0, 1.0, 0.0], [0.0, -1.0, 0.0], [0.6, 0.8, 0.0], [0.0, 0.6, -0.8]):
        assert np.allclose(align_y(np.array(n)) @ [0, 1, 0], n, atol=1e-12)
    assert np.allclose(turn_y(np.pi / 2) @ [0, 0, 1], [1, 0, 0], atol=1e-12)  # +z to +x: counter-clockwise from above


def test_start_poses_stack_without_overlap():
    """The lowest clear height: on the floor when nothing is below, on top of a sphere straight below, in the gap between two."""
    from render.placement.place import _lowest_free_y

    assert _lowest_free_y(0, 0, 0.1, 1.0, [], []) == 1.0
    assert _lowest_free_y(0, 0, 0.1, 1.0, [np.array([0, 1.0, 0])], [0.1]) == pytest.approx(1.2)
    assert _lowest_free_y(0.1, 0, 0.1, 1.0, [np.array([0, 1.0, 0])], [0.1]) == pytest.approx(1.0 + np.sqrt(0.04 - 0.01))
    gap = [np.array([0, 1.0, 0]), np.array([0, 1.5, 0])]  # 0.3 m between their surfaces: room for a 0.2 m ball
    assert _lowest_free_y(0, 0, 0.1, 1.0, gap, [0.1, 0.1]) == pytest.approx(1.2)
    assert _lowest_free_y(0, 0, 0.2, 1.0, gap, [0.1, 0.1]) == pytest.approx(1.8)  # no room for 0.4 m: above both
