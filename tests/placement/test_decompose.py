"""The convex decomposition: parts that cover the render mesh, computed once and cached atomically."""

from __future__ import annotations

import numpy as np
import trimesh

from render.placement import decompose
from render.placement.config import Decomposition
from render.placement.meshes import Mesh
from tests.placement.shapes import COARSE, l_prism

PARAMS = Decomposition(**COARSE)


def mesh_of(m: trimesh.Trimesh) -> Mesh:
    return Mesh(np.asarray(m.vertices, float), np.asarray(m.faces, np.int64))


def test_parts_cover_the_mesh(tmp_path):
    """Every point of the L-prism's surface lies in some part's hull (trimesh's own hulls), within CoACD's 0.5 mm of slack."""
    ell = l_prism()
    parts = decompose.convex_parts(mesh_of(ell), PARAMS, "test", tmp_path)
    assert len(parts) >= 2  # an L is not convex
    hulls = [trimesh.convex.convex_hull(p) for p in parts]
    pts = np.vstack([ell.vertices, trimesh.sample.sample_surface(ell, 2000, seed=0)[0]])
    outside = np.min([-trimesh.proximity.signed_distance(h, pts) for h in hulls], axis=0)  # > 0: outside that hull
    assert outside.max() <= 5e-4, outside.max()
    # and not much more: the parts' volume is within 10 % of the solid's (CoACD's concavity threshold 0.1)
    assert sum(h.volume for h in hulls) <= 1.1 * ell.volume


def test_a_convex_mesh_is_its_own_part(tmp_path, monkeypatch):
    box = trimesh.creation.box(extents=[0.1, 0.2, 0.3])
    monkeypatch.setattr(decompose, "_run_coacd", lambda *a: (_ for _ in ()).throw(AssertionError("CoACD ran")))
    parts = decompose.convex_parts(mesh_of(box), PARAMS, "test", tmp_path)
    assert len(parts) == 1 and np.array_equal(parts[0], box.vertices)


def test_computed_once_then_read(tmp_path, monkeypatch):
    torus = mesh_of(trimesh.creation.torus(0.04, 0.012, major_sections=16, minor_sections=8))
    first = decompose.convex_parts(torus, PARAMS, "test", tmp_path)
    files = list((tmp_path / "coacd").iterdir())
    assert [f.name for f in files] == [f"{decompose.cache_key(torus, PARAMS)}.obj"]  # one file, no temporary left
    monkeypatch.setattr(decompose, "_run_coacd", lambda *a: (_ for _ in ()).throw(AssertionError("CoACD ran again")))
    again = decompose.convex_parts(torus, PARAMS, "test", tmp_path)
    assert len(again) == len(first) and all(np.array_equal(a, b) for a, b in zip(first, again))
    # the file is a plain OBJ, one object per part, whose vertices trimesh reads as the parts'
    assert files[0].read_text().count("\no part") == len(first)
    assert np.allclose(trimesh.load(files[0], force="mesh", process=False).vertices, np.concatenate(first), rtol=0, atol=1e-12)


def test_the_key_follows_mesh_and_parameters():
    a = mesh_of(trimesh.creation.box(extents=[0.1, 0.1, 0.1]))
    b = Mesh(a.vertices * 1.001, a.faces)
    assert decompose.cache_key(a, PARAMS) != decompose.cache_key(b, PARAMS)
    assert decompose.cache_key(a, PARAMS) != decompose.cache_key(a, Decomposition(**{**COARSE, "threshold": 0.2}))
    assert decompose.cache_key(a, PARAMS) == decompose.cache_key(Mesh(a.vertices.copy(), a.faces.copy()), PARAMS)


def test_an_unwritable_cache_falls_back(tmp_path, monkeypatch):
    """A cache folder that cannot be made (a file is in the way): the parts go to the fallback folder."""
    blocked = tmp_path / "blocked"
    blocked.write_text("")
    monkeypatch.setattr(decompose, "_fallback_dir", lambda: tmp_path / "fallback")
    parts = decompose.convex_parts(mesh_of(l_prism()), PARAMS, "test", blocked)
    assert parts and len(list((tmp_path / "fallback" / "coacd").glob("*.obj"))) == 1


def test_default_cache_dir(monkeypatch, tmp_path):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert decompose.default_cache_dir() == tmp_path / "render"
