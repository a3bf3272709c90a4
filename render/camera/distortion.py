"""Lens distortion: Brown-Conrady exactly as OpenCV's ``projectPoints``, Kannala-Brandt as ``cv2.fisheye``.

Coefficients are a length-8 sequence in OpenCV order
``(k1, k2, p1, p2, k3, k4, k5, k6)`` (``k4..k6`` are the rational terms),
applied to normalised image coordinates ``x = X/Z, y = Y/Z``::

    r2     = x^2 + y^2
    radial = (1 + k1 r2 + k2 r2^2 + k3 r2^3) / (1 + k4 r2 + k5 r2^2 + k6 r2^3)
    x_d    = x radial + 2 p1 x y + p2 (r2 + 2 x^2)
    y_d    = y radial + p1 (r2 + 2 y^2) + 2 p2 x y

The fisheye model (``cv2.fisheye``, Kannala-Brandt) takes 4 coefficients
``(k1, k2, k3, k4)``, applied to the equidistant coordinates
``(a, b) = theta (X, Y) / sqrt(X^2 + Y^2)`` of a camera-frame point at the
angle ``theta`` from the optical axis (:func:`fisheye_distort`)::

    theta_d  = theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6 + k4 theta^8)
    (x', y') = theta_d / theta (a, b)

The functions use arithmetic only, so they accept numpy arrays, Python
floats and Dr.Jit arrays alike (the renderer's ray generator calls them);
those that need a square root or a clamp take the namespace ``xp``
(:mod:`render.camera.arith`).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from .arith import NUMPY, Arith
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


# ------------------------------------------------------------------ fisheye (cv2.fisheye)
def fisheye_factor(theta2: Array, k: Array) -> Array:
    """``theta_d / theta = 1 + k1 theta^2 + k2 theta^4 + k3 theta^6 + k4 theta^8`` of ``theta^2``."""
    k1, k2, k3, k4 = k[0], k[1], k[2], k[3]
    return 1.0 + theta2 * (k1 + theta2 * (k2 + theta2 * (k3 + theta2 * k4)))


def fisheye_slope(theta: Array, k: Array) -> Array:
    """``d theta_d / d theta = 1 + 3 k1 theta^2 + 5 k2 theta^4 + 7 k3 theta^6 + 9 k4 theta^8``."""
    k1, k2, k3, k4 = k[0], k[1], k[2], k[3]
    t2 = theta * theta
    return 1.0 + t2 * (3.0 * k1 + t2 * (5.0 * k2 + t2 * (7.0 * k3 + t2 * 9.0 * k4)))


def fisheye_theta_d(theta: Array, k: Array) -> Array:
    """The distorted angle ``theta_d`` (radians; the normalised image radius)."""
    return theta * fisheye_factor(theta * theta, k)


def fisheye_distort(a: Array, b: Array, k: Array) -> tuple[Array, Array]:
    """Kannala-Brandt distortion of equidistant coordinates, as ``cv2.fisheye``.

    Parameters
    ----------
    a, b : array_like
        ``theta (X, Y) / sqrt(X^2 + Y^2)``: the direction's angle from the
        axis (radians) along its azimuth
        (:func:`render.camera.projection.camera_to_normalised`).
    k : sequence of 4 floats
        ``(k1, k2, k3, k4)``.

    Returns
    -------
    x', y' : array_like
        ``theta_d (X, Y) / sqrt(X^2 + Y^2)``, the coordinates ``K`` maps to pixels.
    """
    f = fisheye_factor(a * a + b * b, k)
    return a * f, b * f


def fisheye_theta(theta_d: Array, k: Array, xp: Arith = NUMPY, iterations: int = UNDISTORT_ITERATIONS) -> Array:
    """``theta`` from ``theta_d`` by Newton's method, starting at ``theta = theta_d``.

    A fixed number of iterations, each clamped to ``[0, pi]``, keeps it a
    straight-line program that the renderer traces into its kernel. Where
    ``theta_d(theta)`` is monotonic (checked by :func:`fisheye_fold_deg`)
    it converges to the one root; :func:`fisheye_inverse_error_px` measures
    how well.
    """
    t = theta_d
    for _ in range(iterations):
        t = t - (fisheye_theta_d(t, k) - theta_d) / fisheye_slope(t, k)
        t = xp.minimum(xp.maximum(t, 0.0), math.pi)
    return t


def fisheye_undistort(xd: Array, yd: Array, k: Array, xp: Arith = NUMPY, iterations: int = UNDISTORT_ITERATIONS) -> tuple[Array, Array]:
    """Invert :func:`fisheye_distort`: ``(x', y')`` to equidistant ``(a, b)``.

    ``(a, b) = (x', y') theta / theta_d = (x', y') / (theta_d / theta)``,
    which needs no division by the radius (exact on the axis).
    """
    theta = fisheye_theta(xp.sqrt(xd * xd + yd * yd), k, xp, iterations)
    f = fisheye_factor(theta * theta, k)
    return xd / f, yd / f


def fisheye_fold_deg(k: ArrayLike, theta_max: float) -> float | None:
    """Smallest angle (degrees) in ``(0, theta_max]`` where ``theta_d`` stops growing; ``None`` if it never does.

    ``d theta_d / d theta`` is a quartic in ``s = theta^2``: its real roots
    in ``(0, theta_max^2]`` are found exactly, and a grid of 4097 angles
    catches a double root that only touches zero.
    """
    k1, k2, k3, k4 = (float(c) for c in k)
    folds = []
    coeffs = [9.0 * k4, 7.0 * k3, 5.0 * k2, 3.0 * k1, 1.0]
    if any(coeffs[:-1]):
        for s in np.roots(coeffs):
            if abs(s.imag) <= 1e-9 * max(1.0, abs(s.real)) and 0.0 < s.real <= theta_max * theta_max:
                folds.append(math.sqrt(s.real))
    theta = np.linspace(0.0, theta_max, 4097)
    bad = theta[fisheye_slope(theta, (k1, k2, k3, k4)) <= 0.0]
    if bad.size:
        folds.append(float(bad[0]))
    return math.degrees(min(folds)) if folds else None


def fisheye_inverse_error_px(K: ArrayLike, k: ArrayLike, theta_max: float, samples: int = 4097) -> float:
    """Largest round-trip error of :func:`fisheye_theta` inside the image circle, in pixels.

    Every radius ``theta_d(theta)`` for ``theta`` on a grid over
    ``[0, theta_max]`` is inverted with the renderer's iteration count and
    distorted again; the error in the normalised radius times the larger
    focal length is the pixel error.
    """
    K = np.asarray(K, float)
    theta = np.linspace(0.0, theta_max, samples)
    rd = fisheye_theta_d(theta, k)
    with np.errstate(all="ignore"):
        err = np.abs(fisheye_theta_d(fisheye_theta(rd, k), k) - rd) * max(K[0, 0], K[1, 1], abs(K[0, 1]))
    if not np.all(np.isfinite(err)):
        return float("inf")
    return float(err.max())
