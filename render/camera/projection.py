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

===============  ===========================================  ==========================
model            camera point -> normalised ``(x, y)``         chief ray of ``(x, y)``
===============  ===========================================  ==========================
pinhole          ``(X/Z, Y/Z)``, then Brown-Conrady            from the origin along
thin_lens        (:mod:`render.camera.distortion`)             ``(x, y, 1)``
orthographic     ``(X, Y)``, never distorted                   from ``(x, y, 0)`` along +z
fisheye          ``theta (X, Y) / sqrt(X^2 + Y^2)`` with       from the origin along
                 ``theta = atan2(sqrt(X^2 + Y^2), Z)``, then   ``(x sinc, y sinc, cos)``
                 Kannala-Brandt (``cv2.fisheye``)              of ``theta = |(x, y)|``
equirectangular  longitude, latitude ``(atan2(X, Z),           from the origin along
                 atan2(Y, sqrt(X^2 + Z^2)))``, never           ``(cos y sin x, sin y,
                 distorted                                     cos y cos x)``
===============  ===========================================  ==========================

For the fisheye, ``K`` then maps the distorted ``(x', y')`` to pixels with
its skew ``s``: ``u = fx (x' + alpha y') + cx`` with OpenCV's
``alpha = s / fx``. For the equirectangular model ``K`` is the affine map
of longitude and latitude (radians) onto the image,
``[[W / 2 pi, 0, (W-1)/2], [0, H / pi, (H-1)/2], [0, 0, 1]]``, i.e.
``u = (lon + pi) / 2 pi W - 0.5`` and ``v = (lat + pi/2) / pi H - 0.5``
(+y down: latitude grows downwards).

The functions that need square roots or trigonometry (the fisheye and the
equirectangular models) take ``xp``, the namespace of the array library
(:mod:`render.camera.arith`; numpy by default).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .arith import NUMPY, Arith
from .distortion import distort, fisheye_distort, fisheye_undistort, undistort
from .intrinsics import Array, normalised_to_pixel, pixel_to_normalised

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

#: models whose rays all leave one centre of projection through an image plane
PERSPECTIVE = ("pinhole", "thin_lens")
#: a radius that is never 0, so that ``theta / r`` stays finite on the axis
_TINY = 1e-30


def world_to_camera(points_w: ArrayLike, R: ArrayLike, t: ArrayLike) -> np.ndarray:
    """``X_c = R X_w + t`` for points of shape (N, 3) (metres)."""
    return np.asarray(points_w, float) @ np.asarray(R, float).T + np.asarray(t, float)


def camera_to_normalised(X: Array, Y: Array, Z: Array, model: str, xp: Arith = NUMPY) -> tuple[Array, Array]:
    """Undistorted normalised coordinates of camera-frame points (see the module table)."""
    if model == "orthographic":
        return X, Y
    if model == "fisheye":
        r = xp.sqrt(X * X + Y * Y)
        scale = xp.atan2(r, Z) / xp.maximum(r, _TINY)
        return X * scale, Y * scale
    if model == "equirectangular":
        return xp.atan2(X, Z), xp.atan2(Y, xp.sqrt(X * X + Z * Z))
    return X / Z, Y / Z


def distort_normalised(x: Array, y: Array, model: str, dist: Array | None) -> tuple[Array, Array]:
    """The model's lens distortion of normalised coordinates (none: unchanged).

    ``dist``: Brown-Conrady's 8 coefficients for pinhole and thin lens,
    the fisheye's ``(k1, k2, k3, k4)``; ignored by the orthographic and
    equirectangular models.
    """
    if dist is None or model in ("orthographic", "equirectangular"):
        return x, y
    if model == "fisheye":
        return fisheye_distort(x, y, dist)
    return distort(x, y, dist)


def undistort_normalised(xd: Array, yd: Array, model: str, dist: Array | None, xp: Arith = NUMPY) -> tuple[Array, Array]:
    """Invert :func:`distort_normalised` (Newton, a fixed number of iterations)."""
    if dist is None or model in ("orthographic", "equirectangular"):
        return xd, yd
    if model == "fisheye":
        return fisheye_undistort(xd, yd, dist, xp)
    return undistort(xd, yd, dist)


def project_camera(X: Array, Y: Array, Z: Array, model: str, K: Array, dist: Array | None = None, xp: Arith = NUMPY) -> tuple[Array, Array]:
    """Pixel ``(u, v)`` of camera-frame points through the full camera model.

    Parameters
    ----------
    X, Y, Z : array_like
        Camera-frame coordinates (metres), any shape.
    model : {"pinhole", "thin_lens", "orthographic", "fisheye", "equirectangular"}
    K : (3, 3) array_like
    dist : sequence of floats, optional
        Pinhole and thin lens: ``(k1, k2, p1, p2, k3, k4, k5, k6)``; fisheye:
        ``(k1, k2, k3, k4)``; ``None`` for none (the orthographic and
        equirectangular models ignore it).
    xp : Arith
        The array library's functions (:mod:`render.camera.arith`).
    """
    x, y = camera_to_normalised(X, Y, Z, model, xp)
    x, y = distort_normalised(x, y, model, dist)
    return normalised_to_pixel(x, y, K)


def normalised_ray(x: Array, y: Array, model: str, xp: Arith = NUMPY) -> tuple[tuple[Array, Array, Array], tuple[Array, Array, Array]]:
    """Chief ray of undistorted normalised coordinates, camera frame.

    Returns
    -------
    origin, direction : tuple of 3 (array_like or float)
        Pinhole and thin lens: ``direction`` is not normalised (its z is 1);
        fisheye and equirectangular: unit length. Constant components are
        Python floats, so that a kernel tracing this adds no operation.
    """
    if model == "orthographic":
        return (x, y, 0.0), (0.0, 0.0, 1.0)
    if model == "fisheye":
        theta = xp.sqrt(x * x + y * y)
        sinc = xp.sin(theta) / xp.maximum(theta, _TINY)  # x = y = 0 on the axis: (0, 0, 1)
        return (0.0, 0.0, 0.0), (x * sinc, y * sinc, xp.cos(theta))
    if model == "equirectangular":
        cos_lat = xp.cos(y)
        return (0.0, 0.0, 0.0), (cos_lat * xp.sin(x), xp.sin(y), cos_lat * xp.cos(x))
    return (0.0, 0.0, 0.0), (x, y, 1.0)


def in_image_circle(xd: Array, yd: Array, radius: Array) -> Array:
    """Whether distorted normalised fisheye coordinates lie inside the image circle.

    ``radius`` is ``theta_d`` at half the circle's angle
    (:attr:`render.camera.model.CameraModel.image_circle_radius`); ``theta_d``
    grows monotonically up to it, so comparing radii compares angles.
    """
    return xd * xd + yd * yd <= radius * radius


def pixel_ray(u: Array, v: Array, model: str, K: Array, dist: Array | None = None, xp: Arith = NUMPY) -> tuple[tuple[Array, Array, Array], tuple[Array, Array, Array]]:
    """Chief ray of pixel positions: the inverse of :func:`project_camera` up to depth.

    Returns
    -------
    origin, direction : tuple of 3 array_like
        Camera frame; ``direction`` has z = 1 (pinhole, thin lens) or unit
        length (fisheye, equirectangular). A fisheye pixel outside the image
        circle gets a ray too (:func:`in_image_circle` tells which are real).
    """
    x, y = pixel_to_normalised(u, v, K)
    x, y = undistort_normalised(x, y, model, dist, xp)
    return normalised_ray(x, y, model, xp)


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
    dist : sequence of floats, optional
        ``(k1, k2, p1, p2, k3, k4, k5, k6)`` (fisheye: ``(k1, k2, k3, k4)``);
        ``None`` for none.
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
    """Camera-frame chief-ray directions through pixels, shape (..., 3).

    The inverse of :func:`project_points` up to depth: undistorts when
    ``dist`` is given. Pinhole and thin lens: z = 1; fisheye and
    equirectangular: unit vectors.
    """
    with np.errstate(all="ignore"):  # fisheye pixels far outside the image circle may not invert
        _, d = pixel_ray(np.asarray(u, float), np.asarray(v, float), model, np.asarray(K, float), dist)
    return np.stack(np.broadcast_arrays(*d), axis=-1)
