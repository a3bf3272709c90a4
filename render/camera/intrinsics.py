"""Intrinsics ``K = [[fx, s, cx], [0, fy, cy], [0, 0, 1]]``: normalised coordinates <-> pixels.

Pixel ``(0, 0)`` is the centre of the top-left pixel (OpenCV). ``K`` may be a
numpy array or nested lists of Dr.Jit values: the functions use arithmetic
only, so the render kernel calls them too.
"""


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
