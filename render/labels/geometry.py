"""Each object's model frame, its 3D box and mesh, and its pose in the camera.

An object's *model frame* is its local frame (the shape before its
transform, :mod:`render.scene.description`) with the object's ``scale``
applied, so that a world point is ``X_w = R_obj X_m + p`` with ``R_obj``
the rotation of ``rotation_deg`` and ``p`` the position: the pose is a pure
rotation and translation (what OpenCV and BOP take) and the model carries
the size. In that frame (metres, ``s`` the per-axis scale):

============================  ===============================================
shape                         model geometry
============================  ===============================================
sphere                        radius ``r``: ``|X_m / s| = r``
box                           ``[-size/2, size/2] s``
rectangle, boards             ``[-w/2, w/2] x [-h/2, h/2] x {0}`` (scaled)
disk                          radius ``r`` in the xy plane (scaled)
cylinder                      radius ``r`` (scaled), ``z`` from 0 to ``length s_z``
mesh                          the file's vertices times ``s``
asset                         the asset's parts (asset frame, metres) times ``s``
============================  ===============================================

Boxes, rectangles, boards and meshes are polygonal: :func:`model_mesh` gives
their exact triangle mesh (for BOP's ``models/``); spheres, disks and
cylinders are analytic in the renderer and have none.
"""

from __future__ import annotations

import functools
import itertools
from pathlib import Path
from typing import TYPE_CHECKING, Optional

import numpy as np

if TYPE_CHECKING:
    import trimesh

    from ..scene.description import Object

#: shapes whose surface is exactly a triangle mesh
POLYGONAL = ("box", "rectangle", "mesh", "asset", "chessboard", "charuco", "circles_grid")
#: the printed calibration boards: rectangles of their print's size
BOARDS = ("chessboard", "charuco", "circles_grid")


@functools.lru_cache(maxsize=64)
def _mesh_file(path: str, mtime_ns: int, size: int) -> trimesh.Trimesh:
    """A mesh file's triangles as they are stored (no merging or reordering); cached per file version."""
    import trimesh

    return trimesh.load(path, force="mesh", process=False)


def _file_mesh(path: str) -> trimesh.Trimesh:
    st = Path(path).stat()
    return _mesh_file(str(path), st.st_mtime_ns, st.st_size)


def _asset(obj: Object):
    """The object's asset, as the renderer reads it (:func:`render.scene.asset_import.read_asset`, cached)."""
    from ..scene.asset_nodes import object_asset

    return object_asset(obj.file, obj.units, obj.node)


def _half_extents(obj: Object) -> np.ndarray:
    """Half sizes (x, y, z) of a box-like shape before ``scale`` (z = 0 for the flat ones)."""
    if obj.shape == "box":
        return np.asarray(obj.size, float) / 2.0
    if obj.shape == "rectangle":
        return np.array([obj.size[0] / 2.0, obj.size[1] / 2.0, 0.0])
    w, h = obj.board_size_m()
    return np.array([w / 2.0, h / 2.0, 0.0])


def model_box(obj: Object) -> tuple[np.ndarray, np.ndarray]:
    """The axis-aligned box of the object in its model frame: ``(lo, hi)``, each (3,), metres."""
    s = obj.scale_vector()
    if obj.shape == "mesh":
        v = np.asarray(_file_mesh(obj.file).vertices, float) * s
        return v.min(axis=0), v.max(axis=0)
    if obj.shape == "asset":
        lo, hi = _asset(obj).bounds() * s
        return lo, hi
    if obj.shape == "sphere":
        lo, hi = -np.full(3, obj.radius), np.full(3, obj.radius)
    elif obj.shape == "disk":
        lo, hi = np.array([-obj.radius, -obj.radius, 0.0]), np.array([obj.radius, obj.radius, 0.0])
    elif obj.shape == "cylinder":
        lo, hi = np.array([-obj.radius, -obj.radius, 0.0]), np.array([obj.radius, obj.radius, obj.length])
    else:
        hi = _half_extents(obj)
        lo = -hi
    return lo * s, hi * s


def box_corners(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The 8 corners of the box ``[lo, hi]``, shape (8, 3).

    Corner ``k`` takes ``hi`` on axis x when bit 2 of ``k`` is set, on y for
    bit 1, on z for bit 0 (so corner 0 is ``lo`` and corner 7 is ``hi``).
    """
    return np.array([[(lo, hi)[bit][axis] for axis, bit in enumerate(bits)] for bits in itertools.product((0, 1), repeat=3)], float)


def model_mesh(obj: Object) -> Optional[trimesh.Trimesh]:
    """The object's exact triangle mesh in its model frame (metres), or ``None`` for an analytic shape."""
    import trimesh

    if obj.shape not in POLYGONAL:
        return None
    s = obj.scale_vector()
    if obj.shape == "mesh":
        mesh = _file_mesh(obj.file)
        return trimesh.Trimesh(np.asarray(mesh.vertices, float) * s, np.asarray(mesh.faces), process=False)
    if obj.shape == "asset":  # every part in one mesh (vertices of different parts not merged)
        parts = _asset(obj).parts
        starts = np.cumsum([0] + [len(p.positions) for p in parts[:-1]])
        return trimesh.Trimesh(np.concatenate([p.positions for p in parts]) * s,
                               np.concatenate([p.faces + k for p, k in zip(parts, starts)]), process=False)
    if obj.shape == "box":
        return trimesh.creation.box(extents=2.0 * _half_extents(obj) * s)
    a, b, _ = _half_extents(obj) * s
    quad = np.array([[-a, -b, 0.0], [a, -b, 0.0], [a, b, 0.0], [-a, b, 0.0]])
    return trimesh.Trimesh(quad, np.array([[0, 1, 2], [0, 2, 3]]), process=False)  # counter-clockwise: normal +z


def model_to_world(obj: Object, time_s: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """``(R_obj (3, 3), p (3,))`` with ``X_w = R_obj X_m + p`` at ``time_s`` seconds."""
    return obj.rotation_at(time_s), obj.to_world(time_s)[:3, 3]


def pose_in_camera(obj: Object, R: np.ndarray, t: np.ndarray, time_s: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """The object's pose in the camera (OpenCV): ``X_c = R_m2c X_m + t_m2c``.

    Parameters
    ----------
    obj : render.scene.description.Object
    R, t : (3, 3), (3,) array_like
        The camera's world-to-camera rotation and translation (metres).
    time_s : float
        Seconds since the frame's start (an object with ``velocity_mps`` or
        ``angular_velocity_dps`` moves).

    Returns
    -------
    R_m2c : (3, 3) ndarray
    t_m2c : (3,) ndarray
        Metres.
    """
    R, t = np.asarray(R, float), np.asarray(t, float)
    R_obj, p = model_to_world(obj, time_s)
    return R @ R_obj, R @ p + t
