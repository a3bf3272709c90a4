"""The OpenCV camera a calibration of a real lens would find.

A grid of pixel centres over the whole image (edges included) is traced back
along its chief ray (:meth:`~render.camera.lens.system.LensSystem.chief_rays`)
to the plane in focus, where a calibration target would be sharp. ``K`` and
the distortion coefficients are then fitted (Levenberg-Marquardt, SciPy) so
that OpenCV's own projection (``cv2.projectPoints``, or ``cv2.fisheye``'s for
a lens whose field reaches :data:`FISHEYE_FIELD_DEG`) of those points
lands on the pixels; the RMS residual is reported in pixels. With the pose
fixed at the identity the fit has no gauge freedom, unlike a calibration,
which also fits the board's pose.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...errors import KeyedError

#: half-diagonal field (degrees) from which the fit uses cv2.fisheye (Kannala-Brandt):
#: Brown-Conrady's polynomial in tan(theta) cannot follow a mapping towards 90 degrees
FISHEYE_FIELD_DEG = 60.0
#: grid of the fit (points across the long side)
FIT_POINTS_ACROSS = 41
#: fewest chief rays the fit takes: three residuals per parameter (2 per point, 9 parameters)
MIN_FIT_POINTS = 14


@dataclass(frozen=True)
class OpenCVFit:
    """``K`` (3, 3), ``dist`` (8 for ``cv2``'s model: ``k1, k2, p1, p2, k3, k4, k5, k6``; 4 for ``cv2.fisheye``), the model and the RMS residual (px)."""

    K: np.ndarray
    dist: np.ndarray
    model: str
    rms_px: float


def fit_points(system) -> tuple[np.ndarray, np.ndarray]:
    """The fit's data: camera-frame points on the plane in focus (N, 3, metres) and their pixels (N, 2).

    Pixels outside the image circle, or whose chief ray leaves backwards
    (beyond 90 degrees: no point of the plane in focus), are left out.
    """
    n_u = FIT_POINTS_ACROSS if system.width >= system.height else max(3, round(FIT_POINTS_ACROSS * system.width / system.height))
    n_v = FIT_POINTS_ACROSS if system.height > system.width else max(3, round(FIT_POINTS_ACROSS * system.height / system.width))
    u, v = np.meshgrid(np.linspace(0.0, system.width - 1.0, n_u), np.linspace(0.0, system.height - 1.0, n_v))
    u, v = u.ravel(), v.ravel()
    # a fisheye's image circle may not fill the sensor: fit where light arrives
    xs, ys = system.sensor_points(u, v)
    keep = np.hypot(xs, ys) <= system.image_circle_mm
    u, v = u[keep], v[keep]
    origin, direction = system.chief_rays(u, v)
    t = (system.focus_distance_m - origin[:, 2]) / direction[:, 2]
    points = origin + direction * t[:, None]
    ok = np.isfinite(points).all(axis=1) & (direction[:, 2] > 0)
    return points[ok], np.stack([u, v], axis=-1)[ok]


def fit_opencv(system) -> OpenCVFit:
    """Fit OpenCV's camera to a :class:`~render.camera.lens.system.LensSystem` (module docstring)."""
    import cv2
    from scipy.optimize import least_squares

    points, uv = fit_points(system)
    if len(points) < MIN_FIT_POINTS:  # too few to fit 9 parameters: the lens forms no image on this sensor
        raise KeyedError("camera.lens.prescription",
                         f"{system.prescription.path or system.prescription.name}: the chief rays of only {len(points)} of the "
                         f"{FIT_POINTS_ACROSS}-across grid of pixels reach the plane in focus: this lens forms no image on this sensor")
    half_field = math.degrees(np.max(np.arctan2(np.hypot(points[:, 0], points[:, 1]), points[:, 2])))
    fisheye = half_field >= FISHEYE_FIELD_DEG
    zero = np.zeros(3)
    # parameters: fx, fy, cx, cy, then cv2.fisheye's k1..k4 or cv2's k1, k2, p1, p2, k3
    n_dist = 4 if fisheye else 5
    obj = points.reshape(-1, 1, 3)
    projector = cv2.fisheye.projectPoints if fisheye else cv2.projectPoints

    def camera(x):
        return np.array([[x[0], 0.0, x[2]], [0.0, x[1], x[3]], [0.0, 0.0, 1.0]])

    def project(x):
        return projector(obj, zero, zero, camera(x), x[4:])[0].reshape(-1, 2)

    # first guess: the paraxial focal length over the pitch, centred on the axis, no distortion
    f0 = system.first_order.efl_mm / system.pixel_pitch_mm
    x0 = np.concatenate([[f0, f0, system.cx, system.cy], np.zeros(n_dist)])
    x = least_squares(lambda x: (project(x) - uv).ravel(), x0, method="lm", x_scale="jac").x
    rms = float(np.sqrt(np.mean(np.sum((project(x) - uv) ** 2, axis=1))))
    K = camera(x)
    dist = np.array(x[4:], float) if fisheye else np.concatenate([x[4:], np.zeros(3)])
    return OpenCVFit(K=K, dist=dist, model="fisheye" if fisheye else "opencv", rms_px=rms)
