"""K and its inverse (render.camera.intrinsics) against numpy's matrix product and solver and OpenCV.

``normalised_to_pixel`` must equal ``K @ (x, y, 1)`` and
``pixel_to_normalised`` ``solve(K, (u, v, 1))`` for a general K (fx != fy,
off-centre principal point, skew); with zero skew the pixels equal
``cv2.projectPoints`` of the points ``(x, y, 1)`` with no distortion.
Tolerance: float64 evaluated in another order, a few ulp of ~1e3 px.
"""

from __future__ import annotations

import cv2
import numpy as np

from render.camera.intrinsics import normalised_to_pixel, pixel_to_normalised

K = np.array([[612.5, 7.25, 301.7], [0.0, 598.25, 255.1], [0.0, 0.0, 1.0]])
PIXEL_TOL = 1e-9
NORMALISED_TOL = 1e-14


def points(n=1000, seed=4):
    return np.random.default_rng(seed).uniform(-0.9, 0.9, (2, n))


def test_normalised_to_pixel_is_K_times_the_point():
    x, y = points()
    u, v = normalised_to_pixel(x, y, K)
    ref = K @ np.stack([x, y, np.ones_like(x)])
    err = max(np.abs(u - ref[0]).max(), np.abs(v - ref[1]).max())
    print(f"K (x, y, 1): largest difference {err:.1e} px (limit {PIXEL_TOL:g})")
    assert err < PIXEL_TOL
    # skew moves u by s y: the test would notice it dropped (as OpenCV drops it)
    assert np.abs(u - (K[0, 0] * x + K[0, 2])).max() > 5.0


def test_pixel_to_normalised_is_the_inverse_of_K():
    u, v = np.random.default_rng(5).uniform([-0.5, -0.5], [639.5, 479.5], (1000, 2)).T
    x, y = pixel_to_normalised(u, v, K)
    ref = np.linalg.solve(K, np.stack([u, v, np.ones_like(u)]))
    err = max(np.abs(x - ref[0]).max(), np.abs(y - ref[1]).max())
    print(f"K^-1 (u, v, 1): largest difference from numpy's solver {err:.1e} (limit {NORMALISED_TOL:g})")
    assert err < NORMALISED_TOL
    u2, v2 = normalised_to_pixel(x, y, K)
    assert max(np.abs(u2 - u).max(), np.abs(v2 - v).max()) < PIXEL_TOL


def test_without_skew_equals_opencv():
    K0 = K.copy()
    K0[0, 1] = 0.0
    x, y = points(seed=6)
    ref = cv2.projectPoints(np.stack([x, y, np.ones_like(x)], axis=1), np.zeros(3), np.zeros(3), K0, None)[0][:, 0]
    u, v = normalised_to_pixel(x, y, K0)
    err = max(np.abs(u - ref[:, 0]).max(), np.abs(v - ref[:, 1]).max())
    print(f"vs cv2.projectPoints: {err:.1e} px (limit {PIXEL_TOL:g})")
    assert err < PIXEL_TOL
    # and OpenCV's inverse (no distortion: one exact step)
    back = cv2.undistortPoints(ref.reshape(-1, 1, 2), K0, None)[:, 0]
    x2, y2 = pixel_to_normalised(ref[:, 0], ref[:, 1], K0)
    assert max(np.abs(x2 - back[:, 0]).max(), np.abs(y2 - back[:, 1]).max()) < 1e-12


def test_nested_lists_and_scalars_work_as_arrays_do():
    """The render kernel passes K as nested lists and coordinates as scalars of its own type."""
    K_list = K.tolist()
    assert normalised_to_pixel(0.1, -0.2, K_list) == (612.5 * 0.1 + 7.25 * -0.2 + 301.7, 598.25 * -0.2 + 255.1)
    x, y = pixel_to_normalised(301.7, 255.1, K_list)  # the principal point is the optical axis
    assert (x, y) == (0.0, 0.0)
