"""Pinhole projection in OpenCV conventions.

Camera frame: +x right, +y down, +z forward. Extrinsics map world to camera,
``X_c = R X_w + t``. Pixel ``(0, 0)`` is the centre of the top-left pixel.
``K = [[fx, s, cx], [0, fy, cy], [0, 0, 1]]``.
"""

import numpy as np

from .distortion import distort, undistort


def world_to_camera(points_w, R, t):
    """``X_c = R X_w + t`` for points of shape (N, 3) (metres)."""
    return np.asarray(points_w, float) @ np.asarray(R, float).T + np.asarray(t, float)


def camera_to_world(points_c, R, t):
    """Inverse of :func:`world_to_camera`: ``X_w = R^T (X_c - t)``."""
    return (np.asarray(points_c, float) - np.asarray(t, float)) @ np.asarray(R, float)


def normalised_to_pixel(x, y, K):
    """Apply K: normalised coordinates to pixels ``(u, v)``."""
    fx, s, cx, fy, cy = K[0][0], K[0][1], K[0][2], K[1][1], K[1][2]
    return fx * x + s * y + cx, fy * y + cy


def pixel_to_normalised(u, v, K):
    """Invert K: pixels ``(u, v)`` to normalised coordinates (skew honoured)."""
    fx, s, cx, fy, cy = K[0][0], K[0][1], K[0][2], K[1][1], K[1][2]
    y = (v - cy) / fy
    x = (u - cx - s * y) / fx
    return x, y


def project_points(points_w, R, t, K, dist=None):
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

    Returns
    -------
    (N, 2) ndarray
        Pixel coordinates ``(u, v)``.
    """
    pc = world_to_camera(points_w, R, t)
    x, y = pc[:, 0] / pc[:, 2], pc[:, 1] / pc[:, 2]
    if dist is not None:
        x, y = distort(x, y, dist)
    u, v = normalised_to_pixel(x, y, np.asarray(K, float))
    return np.stack([u, v], axis=1)


def pixel_rays(u, v, K, dist=None):
    """Camera-frame ray directions ``(x, y, 1)`` through pixels (not normalised).

    The inverse of :func:`project_points` up to depth: undistorts when
    ``dist`` is given.
    """
    xd, yd = pixel_to_normalised(np.asarray(u, float), np.asarray(v, float), np.asarray(K, float))
    if dist is not None:
        xd, yd = undistort(xd, yd, dist)
    return np.stack([xd, yd, np.ones_like(xd)], axis=-1)
