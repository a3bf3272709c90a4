"""Intrinsics ``K = [[fx, s, cx], [0, fy, cy], [0, 0, 1]]``: normalised coordinates <-> pixels.

Pixel ``(0, 0)`` is the centre of the top-left pixel (OpenCV). ``K`` may be a
numpy array or nested lists of Dr.Jit values: the functions use arithmetic
only, so the render kernel calls them too.
"""

from __future__ import annotations

from typing import Any

#: Type of the values that the arithmetic-only camera functions (here and in
#: :mod:`~render.camera.projection`, :mod:`~render.camera.distortion`,
#: :mod:`~render.camera.thin_lens`) accept and return: a numpy ndarray, a
#: Python float or a Dr.Jit array; for ``K`` and the distortion coefficients
#: also a (nested) sequence of those. ``Any``, because Dr.Jit is imported only
#: by :mod:`render.engine`.
Array = Any  # numpy ndarray, Python float or Dr.Jit array


def normalised_to_pixel(x: Array, y: Array, K: Array) -> tuple[Array, Array]:
    """Apply K: normalised coordinates to pixels ``(u, v)``."""
    fx, s, cx, fy, cy = K[0][0], K[0][1], K[0][2], K[1][1], K[1][2]
    return fx * x + s * y + cx, fy * y + cy


def pixel_to_normalised(u: Array, v: Array, K: Array) -> tuple[Array, Array]:
    """Invert K: pixels ``(u, v)`` to normalised coordinates (skew honoured)."""
    fx, s, cx, fy, cy = K[0][0], K[0][1], K[0][2], K[1][1], K[1][2]
    y = (v - cy) / fy
    x = (u - cx - s * y) / fx
    return x, y
