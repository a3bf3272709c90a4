"""Rotations placement draws: uniform over SO(3), about +y, and +y turned onto a normal (3x3 matrices, right-handed)."""

from __future__ import annotations

import numpy as np


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    """A rotation uniform over SO(3) (a normalised 4-D Gaussian is a uniform unit quaternion), (3, 3)."""
    from scipy.spatial.transform import Rotation

    q = rng.normal(size=4)
    return Rotation.from_quat(q / np.linalg.norm(q)).as_matrix()


def turn_y(angle: float) -> np.ndarray:
    """The rotation by ``angle`` radians about +y (counter-clockwise seen from +y), (3, 3)."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def align_y(n: np.ndarray) -> np.ndarray:
    """The smallest rotation taking +y to the unit vector ``n`` (Rodrigues), (3, 3)."""
    y = np.array([0.0, 1.0, 0.0])
    axis, c = np.cross(y, n), float(y @ n)
    s = float(np.linalg.norm(axis))
    if s < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    k = axis / s
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + s * kx + (1 - c) * (kx @ kx)
