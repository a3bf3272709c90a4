"""Extrinsics: world-to-camera ``(R, t)`` in OpenCV axes (x right, y down, z forward)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..errors import KeyedError

if TYPE_CHECKING:
    from numpy.typing import ArrayLike


def look_at(position: ArrayLike, target: ArrayLike, up: ArrayLike = (0.0, 1.0, 0.0), key: str = "camera") -> tuple[np.ndarray, np.ndarray]:
    """World-to-camera rotation and translation of a camera at ``position``.

    The optical axis (+z) points at ``target``; image "up" (-y) leans towards
    the world direction ``up``.

    Returns
    -------
    R : (3, 3) ndarray
        Rows are the camera's x (right), y (down), z (forward) axes in world.
    t : (3,) ndarray
        ``-R @ position``.

    Raises
    ------
    KeyedError
        When ``target`` equals ``position`` or ``up`` is parallel to the view.
    """
    c = np.asarray(position, float)
    z = np.asarray(target, float) - c
    nz = np.linalg.norm(z)
    if nz < 1e-9:
        raise KeyedError(f"{key}.look_at", f"must differ from {key}.position")
    z /= nz
    up = np.asarray(up, float)
    if np.linalg.norm(up) < 1e-12:
        raise KeyedError(f"{key}.up", "must not be the zero vector")
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-6 * np.linalg.norm(up):
        raise KeyedError(f"{key}.up", "must not be parallel to the viewing direction")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z])
    return R, -R @ c


def check_rotation(R: ArrayLike, key: str = "camera.R", tol: float = 1e-6) -> None:
    """Raise :class:`KeyedError` unless ``R`` is orthonormal with det +1."""
    R = np.asarray(R, float)
    err = np.abs(R @ R.T - np.eye(3)).max()
    if err > tol:
        raise KeyedError(key, f"must be orthonormal (|R R^T - I| = {err:.2g} > {tol:g})")
    if np.linalg.det(R) < 0:
        raise KeyedError(key, "must be a rotation (det = -1 is a reflection)")


def camera_centre(R: ArrayLike, t: ArrayLike) -> np.ndarray:
    """Camera centre in world coordinates, ``C = -R^T t``."""
    return -np.asarray(R, float).T @ np.asarray(t, float)
