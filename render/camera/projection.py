"""The camera geometry: one set of functions for numpy and for the render kernel.

Camera frame: +x right, +y down, +z forward. Extrinsics map world to camera,
``X_c = R X_w + t``. Pixel ``(0, 0)`` is the centre of the top-left pixel.
``K = [[fx, s, cx], [0, fy, cy], [0, 0, 1]]`` (for the orthographic model
the affine ``u = X / m + cx``: ``fx = fy = 1 / m``).

Every function here takes its arrays component by component and uses only
arithmetic, so the same code runs on numpy arrays (metadata, photometry,
checks) and on Dr.Jit arrays inside the ray generator of
:mod:`render.engine.camera`; ``K`` and the distortion coefficients may be
numpy arrays or nested lists of Dr.Jit values.

==============  ===========================================  ==========================
model           camera point -> normalised ``(x, y)``         chief ray of ``(x, y)``
==============  ===========================================  ==========================
pinhole         ``(X/Z, Y/Z)``, then Brown-Conrady            from the origin along
thin_lens       (:mod:`render.camera.distortion`)             ``(x, y, 1)``
orthographic    ``(X, Y)``, never distorted                   from ``(x, y, 0)`` along +z
==============  ===========================================  ==========================
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .distortion import distort, undistort
from .intrinsics import Array, normalised_to_pixel, pixel_to_normalised

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

#: models whose rays all leave one centre of projection
PERSPECTIVE = ("pinhole", "thin_lens")


def world_to_camera(points_w: ArrayLike, R: ArrayLike, t: ArrayLike) -> np.ndarray:
    """``X_c = R X_w + t`` for points of shape (N, 3) (metres)."""
    return np.asarray(points_w, float) @ np.asarray(R, float).T + np.asarray(t, float)


def camera_to_normalised(X: Array, Y: Array, Z: Array, model: str) -> tuple[Array, Array]:
    """Undistorted normalised coordinates of camera-frame points (see the module table)."""
    if model == "orthographic":
        return X, Y
    return X / Z, Y / Z


def project_camera(X: Array, Y: Array, Z: Array, model: str, K: Array, dist: Array | None = None) -> tuple[Array, Array]:
    """Pixel ``(u, v)`` of camera-frame points through the full camera model.

    Parameters
    ----------
    X, Y, Z : array_like
        Camera-frame coordinates (metres), any shape.
    model : {"pinhole", "thin_lens", "orthographic"}
    K : (3, 3) array_like
    dist : sequence of 8 floats, optional
        ``(k1, k2, p1, p2, k3, k4, k5, k6)``; ``None`` for none (the
        orthographic model ignores it).
    """
    x, y = camera_to_normalised(X, Y, Z, model)
    if dist is not None and model != "orthographic":
        x, y = distort(x, y, dist)
    return normalised_to_pixel(x, y, K)


def normalised_ray(x: Array, y: Array, model: str) -> tuple[tuple[Array, Array, Array], tuple[Array, Array, Array]]:
    """Chief ray of undistorted normalised coordinates, camera frame.

    Returns
    -------
    origin, direction : tuple of 3 (array_like or float)
        ``direction`` is not normalised (its z is 1). Constant components
        are Python floats, so that a kernel tracing this adds no operation.
    """
    if model == "orthographic":
        return (x, y, 0.0), (0.0, 0.0, 1.0)
    return (0.0, 0.0, 0.0), (x, y, 1.0)


def pixel_ray(u: Array, v: Array, model: str, K: Array, dist: Array | None = None) -> tuple[tuple[Array, Array, Array], tuple[Array, Array, Array]]:
    """Chief ray of pixel positions: the inverse of :func:`project_camera` up to depth.

    Returns
    -------
    origin, direction : tuple of 3 array_like
        Camera frame; ``direction`` has z = 1.
    """
    x, y = pixel_to_normalised(u, v, K)
    if dist is not None and model != "orthographic":
        x, y = undistort(x, y, dist)
    return normalised_ray(x, y, model)


def project_points(points_w: ArrayLike, R: ArrayLike, t: ArrayLike, K: ArrayLike, dist: ArrayLike | None = None, model: str = "pinhole") -> np.ndarray:
    """Project world points to pixels, as ``cv2.projectPoints`` does.

    Parameters
    ----------
    points_w : (N, 3) array_like
        World points, metres.
    R, t : (3, 3), (3,) array_like
        World-to-camera rotation and translation.
    K : (3, 3) array_like
        Intrinsics, pixels.
    dist : sequence of 8 floats, optional
        ``(k1, k2, p1, p2, k3, k4, k5, k6)``; ``None`` for none.
    model : str
        See the module table.

    Returns
    -------
    (N, 2) ndarray
        Pixel coordinates ``(u, v)``.
    """
    pc = world_to_camera(points_w, R, t)
    u, v = project_camera(pc[:, 0], pc[:, 1], pc[:, 2], model, np.asarray(K, float), dist)
    return np.stack([u, v], axis=1)


def pixel_rays(u: ArrayLike, v: ArrayLike, K: ArrayLike, dist: ArrayLike | None = None, model: str = "pinhole") -> np.ndarray:
    """Camera-frame chief-ray directions through pixels, shape (..., 3), z = 1.

    The inverse of :func:`project_points` up to depth: undistorts when
    ``dist`` is given.
    """
    _, d = pixel_ray(np.asarray(u, float), np.asarray(v, float), model, np.asarray(K, float), dist)
    return np.stack(np.broadcast_arrays(*d), axis=-1)
