"""Brown-Conrady lens distortion, exactly as OpenCV's ``projectPoints``.

Coefficients are a length-8 sequence in OpenCV order
``(k1, k2, p1, p2, k3, k4, k5, k6)`` (``k4..k6`` are the rational terms),
applied to normalised image coordinates ``x = X/Z, y = Y/Z``::

    r2     = x^2 + y^2
    radial = (1 + k1 r2 + k2 r2^2 + k3 r2^3) / (1 + k4 r2 + k5 r2^2 + k6 r2^3)
    x_d    = x radial + 2 p1 x y + p2 (r2 + 2 x^2)
    y_d    = y radial + p1 (r2 + 2 y^2) + 2 p2 x y

The functions use arithmetic only, so they accept numpy arrays, Python
floats and Dr.Jit arrays alike (the renderer's ray generator calls them).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .intrinsics import Array, normalised_to_pixel, pixel_to_normalised

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

#: Newton iterations used to invert the distortion, here and in the renderer.
UNDISTORT_ITERATIONS = 12


def _radial(r2, k):
    k1, k2, _, _, k3, k4, k5, k6 = k
    num = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
    den = 1.0 + r2 * (k4 + r2 * (k5 + r2 * k6))
    dnum = k1 + r2 * (2.0 * k2 + r2 * 3.0 * k3)
    dden = k4 + r2 * (2.0 * k5 + r2 * 3.0 * k6)
    radial = num / den
    dradial = (dnum * den - num * dden) / (den * den)
    return radial, dradial


def distort(x: Array, y: Array, k: Array) -> tuple[Array, Array]:
    """Apply the distortion to normalised coordinates.

    Parameters
    ----------
    x, y : array_like
        Undistorted normalised coordinates (any shape, or Dr.Jit arrays).
    k : sequence of 8 floats
        ``(k1, k2, p1, p2, k3, k4, k5, k6)``.

    Returns
    -------
    x_d, y_d : array_like
        Distorted normalised coordinates, same shape as ``x``.
    """
    p1, p2 = k[2], k[3]
    r2 = x * x + y * y
    radial, _ = _radial(r2, k)
    xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
    yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
    return xd, yd


def distort_jacobian(x: Array, y: Array, k: Array) -> tuple[Array, Array, Array, Array, Array, Array]:
    """Distortion and its 2x2 Jacobian ``d(x_d, y_d) / d(x, y)``.

    Returns
    -------
    xd, yd, j11, j12, j21, j22 : array_like
        ``j12 = d x_d / d y`` and so on.
    """
    p1, p2 = k[2], k[3]
    r2 = x * x + y * y
    radial, dradial = _radial(r2, k)
    xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
    yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
    cross = 2.0 * x * y * dradial + 2.0 * p1 * x + 2.0 * p2 * y
    j11 = radial + 2.0 * x * x * dradial + 2.0 * p1 * y + 6.0 * p2 * x
    j22 = radial + 2.0 * y * y * dradial + 6.0 * p1 * y + 2.0 * p2 * x
    return xd, yd, j11, cross, cross, j22


def undistort(xd: Array, yd: Array, k: Array, iterations: int = UNDISTORT_ITERATIONS) -> tuple[Array, Array]:
    """Invert :func:`distort` by Newton's method, starting at ``(x_d, y_d)``.

    A fixed number of iterations keeps the function a straight-line program,
    so the renderer traces it into its kernel. Whether it converges for given
    coefficients over a given image is checked by :func:`inverse_error_px`.

    Parameters
    ----------
    xd, yd : array_like
        Distorted normalised coordinates.
    k : sequence of 8 floats
        ``(k1, k2, p1, p2, k3, k4, k5, k6)``.

    Returns
    -------
    x, y : array_like
        Undistorted normalised coordinates.
    """
    x, y = xd, yd
    for _ in range(iterations):
        fx_, fy_, a, b, c, d = distort_jacobian(x, y, k)
        rx, ry = fx_ - xd, fy_ - yd
        det = a * d - b * c
        x = x - (d * rx - b * ry) / det
        y = y - (a * ry - c * rx) / det
    return x, y


def is_identity(k: ArrayLike) -> bool:
    """True when every coefficient is zero."""
    return not np.any(np.asarray(k, dtype=float))


def inverse_error_px(K: ArrayLike, k: ArrayLike, width: int, height: int, step_px: float = 4.0) -> float:
    """Largest round-trip error of :func:`undistort` over the image, in pixels.

    Every pixel position on a grid of ``step_px`` (edges included, from
    ``-0.5`` to ``width - 0.5``) is undistorted with the renderer's iteration
    count and distorted again. The distortion must also be one-to-one between
    the principal point and every such position (positive Jacobian
    determinant along the ray from the centre); where it folds over, the error
    is reported as infinite.

    Parameters
    ----------
    K : (3, 3) array_like
        Intrinsics, pixels.
    k : sequence of 8 floats
        Distortion coefficients.
    width, height : int
        Image size, pixels.

    Returns
    -------
    float
        The maximum error in pixels (``inf`` where the inverse does not exist).
    """
    K = np.asarray(K, dtype=float)
    us = np.unique(np.r_[np.arange(-0.5, width - 0.5, step_px), width - 0.5])
    vs = np.unique(np.r_[np.arange(-0.5, height - 0.5, step_px), height - 0.5])
    u, v = np.meshgrid(us, vs)
    xd, yd = pixel_to_normalised(u, v, K)
    with np.errstate(all="ignore"):
        x, y = undistort(xd, yd, k)
        # one-to-one: the determinant stays positive from the centre outwards
        for t in np.linspace(0.0, 1.0, 33)[1:]:
            *_, a, b, c, d = distort_jacobian(t * x, t * y, k)
            if not np.all(a * d - b * c > 0):
                return float("inf")
        xr, yr = distort(x, y, k)
        u2, v2 = normalised_to_pixel(xr, yr, K)
        err = np.hypot(u2 - u, v2 - v)
    if not np.all(np.isfinite(err)):
        return float("inf")
    return float(err.max())
