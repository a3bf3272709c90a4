"""The triangle meshes placement works on: assets read once, the support's exact shape, a ray cast down.

A :class:`Mesh` is ``(vertices, faces)`` in metres in its own frame. Asset
files are read by :func:`read_mesh` through the renderer's own readers
(:func:`render.scene.asset_import.read_asset`), so placement collides the
very triangles that are rendered. The support is the scene object as the
renderer draws it (:func:`support_mesh`).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np

from ..errors import ConfigError


@dataclass(frozen=True, eq=False)
class Mesh:
    """A triangle mesh.

    Attributes
    ----------
    vertices : ndarray, shape (N, 3), float64
        Metres, the mesh's own frame.
    faces : ndarray, shape (M, 3), int64
        Vertex indices, counter-clockwise from the outside.
    """

    vertices: np.ndarray
    faces: np.ndarray

    @cached_property
    def sha256(self) -> str:
        """Of the arrays' bytes (float64 and int64, C order): the decomposition cache's key."""
        h = hashlib.sha256()
        h.update(np.ascontiguousarray(self.vertices, np.float64).tobytes())
        h.update(np.ascontiguousarray(self.faces, np.int64).tobytes())
        return h.hexdigest()

    def centre(self) -> np.ndarray:
        """Centre of the axis-aligned bounds, (3,), metres."""
        return 0.5 * (self.vertices.min(axis=0) + self.vertices.max(axis=0))

    def radius(self) -> float:
        """Radius of the sphere about :meth:`centre` holding every vertex, metres."""
        return float(np.linalg.norm(self.vertices - self.centre(), axis=1).max())

    def scaled(self, scale: float) -> "Mesh":
        return Mesh(self.vertices * scale, self.faces)

    def transformed(self, matrix: np.ndarray) -> "Mesh":
        """The mesh with its vertices mapped by the 4x4 ``matrix``."""
        return Mesh(self.vertices @ matrix[:3, :3].T + matrix[:3, 3], self.faces)


def read_mesh(file: str | Path, units: str, where: str) -> Mesh:
    """Read an asset file's triangles (every part, in the asset frame) in metres, as the renderer reads them.

    Parameters
    ----------
    file : str or pathlib.Path
        A ``.glb``, ``.gltf``, ``.obj`` or ``.ply`` file (:func:`render.scene.asset_import.read_asset`).
    units : {"m", "cm", "mm"}
        The file's length unit.
    where : str
        ``"<file>: <key>"`` naming the config key, for the error line.

    Raises
    ------
    ConfigError
        The file cannot be read or holds no triangles.
    """
    from ..scene.asset_data import AssetError
    from ..scene.asset_import import read_asset

    try:
        asset = read_asset(file, units)
    except AssetError as e:
        raise ConfigError(f"{where}: '{file}': {e}")
    parts = [p for p in asset.parts if len(p.faces)]
    if not parts:
        raise ConfigError(f"{where}: '{file}' holds no triangles")
    offsets = np.cumsum([0] + [len(p.positions) for p in parts])
    v = np.concatenate([np.asarray(p.positions, np.float64) for p in parts])
    f = np.concatenate([np.asarray(p.faces, np.int64) + o for p, o in zip(parts, offsets)])
    return Mesh(v, f)


def _box(size) -> Mesh:
    import trimesh

    m = trimesh.creation.box(extents=size)
    return Mesh(np.asarray(m.vertices, float), np.asarray(m.faces, np.int64))


def support_mesh(obj, where: str) -> Mesh:
    """The world-frame triangles of a scene object as the renderer draws it (``scale``, rotation, position applied).

    Parameters
    ----------
    obj : render.scene.description.Object
    where : str
        ``"<file>: placement.support"``, for the error line.

    Notes
    -----
    Boxes, rectangles and meshes are exact; a sphere, disk or cylinder is
    tessellated finely enough (256 segments: 0.008 % of the radius) that the
    difference is far below the 1 mm placement tolerance for supports under
    10 m.
    """
    import trimesh

    if obj.shape == "box":
        local = _box(obj.size)
    elif obj.shape == "rectangle":
        w, h = obj.size
        local = Mesh(np.array([[-w / 2, -h / 2, 0], [w / 2, -h / 2, 0], [w / 2, h / 2, 0], [-w / 2, h / 2, 0]], float),
                     np.array([[0, 1, 2], [0, 2, 3]], np.int64))
    elif obj.shape == "disk":
        a = np.linspace(0.0, 2 * np.pi, 256, endpoint=False)
        rim = np.stack([obj.radius * np.cos(a), obj.radius * np.sin(a), np.zeros(a.size)], axis=1)
        k = np.arange(a.size)
        local = Mesh(np.vstack([[0.0, 0.0, 0.0], rim]), np.stack([np.zeros(a.size, np.int64), 1 + k, 1 + (k + 1) % a.size], axis=1))
    elif obj.shape == "sphere":
        m = trimesh.creation.icosphere(subdivisions=5, radius=obj.radius)
        local = Mesh(np.asarray(m.vertices, float), np.asarray(m.faces, np.int64))
    elif obj.shape == "cylinder":
        m = trimesh.creation.cylinder(radius=obj.radius, height=obj.length, sections=256)
        local = Mesh(np.asarray(m.vertices, float) + [0, 0, obj.length / 2], np.asarray(m.faces, np.int64))
    elif obj.shape in ("mesh", "asset"):
        local = read_mesh(obj.file, obj.units if obj.shape == "asset" else "m", where)
    else:
        raise ConfigError(f"{where}: a {obj.shape} cannot be a support (a box, rectangle, disk, sphere, cylinder, mesh or asset can)")
    return local.transformed(obj.to_world())


def ray_down(mesh: Mesh, origin: np.ndarray) -> tuple[float, np.ndarray] | None:
    """The first surface of ``mesh`` straight below ``origin``: its height (world y) and unit normal (facing up); None if the ray misses.

    Möller-Trumbore over every triangle, both sides; ``origin`` (3,), metres.
    """
    tri = mesh.vertices[mesh.faces]
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    d = np.array([0.0, -1.0, 0.0])
    p = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, p)
    ok = np.abs(det) > 1e-15
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    s = origin - tri[:, 0]
    u = np.einsum("ij,ij->i", s, p) * inv
    q = np.cross(s, e1)
    v = (q @ d) * inv
    t = np.einsum("ij,ij->i", e2, q) * inv
    hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t >= 0)
    if not hit.any():
        return None
    i = np.flatnonzero(hit)[np.argmin(t[hit])]
    n = np.cross(e1[i], e2[i])
    n = n / np.linalg.norm(n)
    return float(origin[1] - t[i]), (n if n[1] >= 0 else -n)
