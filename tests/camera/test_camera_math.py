"""Camera math (plain numpy, no rendering) against OpenCV and textbook formulas.

References: ``cv2.projectPoints`` (distortion and projection, OpenCV's own
implementation), ``cv2.undistortPoints`` (the inverse), ``cv2.Rodrigues``
(rotations), and the thin-lens formulas written out by hand.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from render.camera import thin_lens
from render.camera.distortion import distort, inverse_error_px, undistort
from render.camera.extrinsics import camera_centre, check_rotation, look_at
from render.camera.projection import pixel_rays, project_points
from render.errors import KeyedError

#: float64 arithmetic in two different evaluation orders agrees to a few ulp
#: of numbers of order 1; 1e-12 leaves room for the rational terms' division.
NORMALISED_TOL = 1e-12
#: the same in pixels: fx ~ 1000 times the normalised tolerance
PIXEL_TOL = 1e-9

# (k1, k2, p1, p2, k3, k4, k5, k6): Brown-Conrady, tangential only, rational
COEFFICIENT_SETS = {
    "barrel": (-0.28, 0.09, 0.0, 0.0, -0.012, 0.0, 0.0, 0.0),
    "pincushion": (0.12, 0.03, 0.0, 0.0, 0.004, 0.0, 0.0, 0.0),
    "tangential": (0.0, 0.0, 0.004, -0.003, 0.0, 0.0, 0.0, 0.0),
    "brown_conrady": (-0.21, 0.07, 0.0015, -0.0011, -0.01, 0.0, 0.0, 0.0),
    "rational": (0.35, -0.12, 0.0012, 0.0008, 0.02, 0.45, -0.05, 0.03),
}


def cv_distort(x, y, k):
    """Distorted normalised coordinates from OpenCV: projectPoints with K = I."""
    pts = np.stack([x, y, np.ones_like(x)], axis=1)
    out, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), np.eye(3), np.asarray(k, float))
    return out[:, 0, 0], out[:, 0, 1]


@pytest.mark.parametrize("name", sorted(COEFFICIENT_SETS))
def test_distort_matches_opencv(name):
    k = COEFFICIENT_SETS[name]
    rng = np.random.default_rng(1)
    x, y = rng.uniform(-0.8, 0.8, (2, 2000))
    xd, yd = distort(x, y, k)
    xr, yr = cv_distort(x, y, k)
    err = max(np.abs(xd - xr).max(), np.abs(yd - yr).max())
    print(f"{name}: largest difference from cv2.projectPoints {err:.2e} (normalised; limit {NORMALISED_TOL:g})")
    assert err < NORMALISED_TOL


def _image_grid(K, width, height, step=8.0):
    """Pixel positions covering the whole image, edges included."""
    us = np.r_[np.arange(-0.5, width - 0.5, step), width - 0.5]
    vs = np.r_[np.arange(-0.5, height - 0.5, step), height - 0.5]
    u, v = np.meshgrid(us, vs)
    return u.ravel(), v.ravel()


@pytest.mark.parametrize("name", sorted(COEFFICIENT_SETS))
def test_undistort_inverts_distort_over_the_image(name):
    """undistort is an inverse of distort over a 640x480 image, and agrees with OpenCV's."""
    k = COEFFICIENT_SETS[name]
    W, H = 640, 480
    K = np.array([[520.0, 0.0, 331.2], [0.0, 505.0, 228.7], [0.0, 0.0, 1.0]])
    u, v = _image_grid(K, W, H)
    xd, yd = (u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1]
    x, y = undistort(xd, yd, k)
    # round trip through OpenCV's forward model, in pixels
    x2, y2 = cv_distort(x, y, k)
    err_px = np.hypot((x2 - xd) * K[0, 0], (y2 - yd) * K[1, 1])
    # OpenCV's own inverse (fixed-point iteration, so many iterations: it
    # contracts by roughly |1 - J| per step, J the distortion's Jacobian)
    pts = np.stack([u, v], axis=1).reshape(-1, 1, 2)
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 500, 1e-14)
    ref = cv2.undistortPoints(pts, K, np.asarray(k, float), criteria=crit)[:, 0, :]
    cv_err = max(np.abs(x - ref[:, 0]).max(), np.abs(y - ref[:, 1]).max())
    print(f"{name}: round trip {err_px.max():.2e} px (limit {PIXEL_TOL:g}); "
          f"from cv2.undistortPoints {cv_err:.2e} normalised (limit 1e-9)")
    assert err_px.max() < PIXEL_TOL
    # OpenCV stops at its criterion: 1e-9 in normalised units is ~5e-7 px
    assert cv_err < 1e-9


def test_project_points_matches_opencv():
    rng = np.random.default_rng(2)
    K = np.array([[612.5, 0.0, 301.7], [0.0, 598.25, 255.1], [0.0, 0.0, 1.0]])
    rvec = np.array([0.31, -0.52, 0.18])
    R, _ = cv2.Rodrigues(rvec)
    t = np.array([0.2, -0.1, 3.5])
    pts = rng.uniform(-1.0, 1.0, (500, 3))
    errors = {}
    for name, k in COEFFICIENT_SETS.items():
        ref, _ = cv2.projectPoints(pts, rvec, t, K, np.asarray(k, float))
        errors[name] = np.abs(project_points(pts, R, t, K, k) - ref[:, 0, :]).max()
    ref, _ = cv2.projectPoints(pts, rvec, t, K, None)
    errors["no distortion"] = np.abs(project_points(pts, R, t, K) - ref[:, 0, :]).max()
    print(f"largest difference from cv2.projectPoints {max(errors.values()):.2e} px (limit {PIXEL_TOL:g}):",
          {n: f"{e:.1e}" for n, e in errors.items()})
    assert max(errors.values()) < PIXEL_TOL


def test_project_points_honours_skew():
    """OpenCV's projectPoints ignores K[0, 1] (checked here), so skew is compared
    with the explicit formula u = fx x_d + s y_d + cx, v = fy y_d + cy, on
    OpenCV's distorted normalised coordinates."""
    rng = np.random.default_rng(3)
    skew = 7.5
    K = np.array([[612.5, skew, 301.7], [0.0, 598.25, 255.1], [0.0, 0.0, 1.0]])
    K0 = K.copy()
    K0[0, 1] = 0.0
    rvec = np.array([-0.2, 0.4, 0.1])
    R, _ = cv2.Rodrigues(rvec)
    t = np.array([0.0, 0.3, 4.0])
    pts = rng.uniform(-1.0, 1.0, (300, 3))
    k = COEFFICIENT_SETS["brown_conrady"]
    with_skew, _ = cv2.projectPoints(pts, rvec, t, K, np.asarray(k, float))
    without, _ = cv2.projectPoints(pts, rvec, t, K0, np.asarray(k, float))
    assert np.array_equal(with_skew, without)  # OpenCV drops the skew

    ndc, _ = cv2.projectPoints(pts, rvec, t, np.eye(3), np.asarray(k, float))
    xd, yd = ndc[:, 0, 0], ndc[:, 0, 1]
    expected = np.stack([K[0, 0] * xd + skew * yd + K[0, 2], K[1, 1] * yd + K[1, 2]], axis=1)
    ours = project_points(pts, R, t, K, k)
    err = np.abs(ours - expected).max()
    print(f"skew {skew}: largest difference from the explicit formula {err:.2e} px (limit {PIXEL_TOL:g}); "
          f"skew moves the points by up to {np.abs(with_skew[:, 0, 0] - expected[:, 0]).max():.1f} px")
    assert err < PIXEL_TOL


def test_pixel_rays_reproject_to_their_pixels():
    """Rays through pixels (skewed K, distortion) land on the same pixels."""
    K = np.array([[520.0, 3.0, 331.2], [0.0, 505.0, 228.7], [0.0, 0.0, 1.0]])
    k = COEFFICIENT_SETS["brown_conrady"]
    u, v = _image_grid(K, 640, 480, step=16.0)
    rays = pixel_rays(u, v, K, k) * 2.7  # any depth along the ray
    ndc, _ = cv2.projectPoints(rays, np.zeros(3), np.zeros(3), np.eye(3), np.asarray(k, float))
    xd, yd = ndc[:, 0, 0], ndc[:, 0, 1]
    u2 = K[0, 0] * xd + K[0, 1] * yd + K[0, 2]
    v2 = K[1, 1] * yd + K[1, 2]
    assert np.abs(u2 - u).max() < PIXEL_TOL
    assert np.abs(v2 - v).max() < PIXEL_TOL


def test_inverse_error_detects_a_folding_distortion():
    """k1 = -0.6: r_d = r (1 - 0.6 r^2) peaks at r^2 = 1/1.8, r_d = 0.497. A
    640x480 image with fx = fy = 320 reaches r_d = 1.25 in its corners, where
    no undistorted point exists: the check must say inf. The mild lens in
    the same image has an inverse, found to float precision."""
    K = np.array([[320.0, 0.0, 319.5], [0.0, 320.0, 239.5], [0.0, 0.0, 1.0]])
    r_peak = math.sqrt(1.0 / 1.8)
    assert r_peak * (1 - 0.6 * r_peak**2) < 0.5 < math.hypot(320 / 320, 240 / 320)
    folding = inverse_error_px(K, (-0.6, 0, 0, 0, 0, 0, 0, 0), 640, 480)
    mild = inverse_error_px(K, COEFFICIENT_SETS["brown_conrady"], 640, 480)
    print(f"inverse error: folding lens {folding} px (must be inf), mild lens {mild:.2e} px (limit 1e-6)")
    assert folding == float("inf")
    # Newton converges quadratically: 12 iterations leave rounding error only
    assert mild < 1e-6


def test_inverse_error_accepts_the_same_lens_on_a_narrower_view():
    """The same k1 = -0.6 is fine where the image stays inside the fold radius
    (r_d <= 0.4 < 0.497 for a 200x150 image at fx = 400)."""
    K = np.array([[400.0, 0.0, 99.5], [0.0, 400.0, 74.5], [0.0, 0.0, 1.0]])
    assert math.hypot(100 / 400, 75 / 400) < 0.4
    assert inverse_error_px(K, (-0.6, 0, 0, 0, 0, 0, 0, 0), 200, 150) < 1e-6


def test_look_at_points_the_optical_axis_at_the_target():
    position = np.array([1.5, 2.0, 4.0])
    target = np.array([-0.3, 0.5, 0.2])
    up = np.array([0.0, 1.0, 0.0])
    R, t = look_at(position, target, up)
    assert np.abs(R @ R.T - np.eye(3)).max() < 1e-12
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-12)
    assert np.allclose(camera_centre(R, t), position, atol=1e-12)
    # target on the optical axis, in front
    tc = R @ target + t
    assert abs(tc[0]) < 1e-12 and abs(tc[1]) < 1e-12 and tc[2] > 0
    assert tc[2] == pytest.approx(np.linalg.norm(target - position), rel=1e-12)
    # OpenCV axes: world up has no x component in the camera and points to -y (image up)
    uc = R @ up
    assert abs(uc[0]) < 1e-12 and uc[1] < 0


def test_look_at_matches_a_hand_built_pose():
    """From (0, 0, 5) looking at the origin with +y up, OpenCV's camera has x
    along world +x (as OpenGL's looking down -z), y down = world -y and z
    forward = world -z: R = diag(1, -1, -1), t = -R C = (0, 0, 5)."""
    R, t = look_at([0.0, 0.0, 5.0], [0.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    assert np.allclose(R, np.diag([1.0, -1.0, -1.0]), atol=1e-15)
    assert np.allclose(t, [0.0, 0.0, 5.0], atol=1e-15)


def test_look_at_rejects_degenerate_input():
    with pytest.raises(KeyedError) as e:
        look_at([1, 2, 3], [1, 2, 3])
    assert e.value.key == "camera.look_at"
    with pytest.raises(KeyedError) as e:
        look_at([0, 0, 0], [0, 5, 0], up=[0, 1, 0])
    assert e.value.key == "camera.up"


def test_check_rotation():
    R, _ = cv2.Rodrigues(np.array([0.3, -1.1, 0.7]))
    check_rotation(R)
    with pytest.raises(KeyedError, match="orthonormal"):
        check_rotation(R * 1.01)
    with pytest.raises(KeyedError, match="reflection"):
        check_rotation(R @ np.diag([1.0, 1.0, -1.0]))


def test_thin_lens_against_hand_computation():
    """50 mm f/2.8 focused at 3 m, circle of confusion 0.03 mm.

    By hand (mm):  H = f^2 / (N c) + f = 2500 / 0.084 + 50 = 29761.905 + 50 = 29811.905
                   near = s (H - f) / (H + s - 2 f) = 3000 * 29761.905 / 32711.905 = 2729.456
                   far  = s (H - f) / (H - s)       = 3000 * 29761.905 / 26811.905 = 3330.077
                   s_i  = f s / (s - f) = 150000 / 2950 = 50.8475
                   A    = f / N = 17.857
    """
    f, N, s, c = 0.050, 2.8, 3.0, 0.03e-3
    H = 29.811905
    near, far = 2.729456, 3.330077
    got = (thin_lens.hyperfocal_distance(f, N, c), *thin_lens.dof_limits(f, N, s, c))
    print(f"hyperfocal, near, far: {got} m; by hand {(H, near, far)} (rel. limits 1e-7, 1e-6, 1e-6)")
    # tolerances: the numbers above are written to 7-8 significant digits
    assert thin_lens.hyperfocal_distance(f, N, c) == pytest.approx(H, rel=1e-7)
    n, fa = thin_lens.dof_limits(f, N, s, c)
    assert n == pytest.approx(near, rel=1e-6)
    assert fa == pytest.approx(far, rel=1e-6)
    assert thin_lens.image_distance(f, s) == pytest.approx(50.8475e-3, rel=1e-5)
    assert thin_lens.aperture_diameter(f, N) == pytest.approx(17.857e-3, rel=1e-4)
    # at the near and far limits the blur circle is the circle of confusion
    # (the textbook limits are exact for a thin lens)
    assert thin_lens.blur_circle_m(near, f, N, s) == pytest.approx(c, rel=1e-5)
    assert thin_lens.blur_circle_m(far, f, N, s) == pytest.approx(c, rel=1e-5)
    # focused beyond H: the far limit is infinity
    assert thin_lens.dof_limits(f, N, 40.0, c)[1] == float("inf")


def test_blur_circle_px_is_blur_circle_m_over_the_pitch():
    """c = A f |z - s_o| / (z (s_o - f)) on the sensor; in pixels with fx = s_i / p."""
    f, N, s_o, pitch = 0.035, 2.0, 2.5, 3.45e-6
    A = f / N
    s_i = f * s_o / (s_o - f)
    fx = s_i / pitch
    z = np.array([0.8, 1.5, 2.5, 4.0, 10.0, 100.0])
    textbook_m = A * f * np.abs(z - s_o) / (z * (s_o - f))
    assert np.allclose(thin_lens.blur_circle_m(z, f, N, s_o), textbook_m, rtol=1e-12, atol=0)
    assert np.allclose(thin_lens.blur_circle_px(z, A, fx, s_o), textbook_m / pitch, rtol=1e-12, atol=0)
    assert thin_lens.blur_circle_px(s_o, A, fx, s_o) == 0.0


def test_thin_lens_intrinsics_from_focal_length_use_the_image_distance(tmp_path):
    """A focused 50 mm lens on a 36 mm wide, 720 px sensor (pitch 50 um) at
    s_o = 2 m: s_i = 50 * 2000 / 1950 = 51.28205 mm, so fx = s_i / p =
    1025.641 px (not f / p = 1000 px); a pinhole with the same keys has 1000."""
    from render.config import validate_frame
    from tests.helpers import ROOT

    raw = {"scene": {"file": str(ROOT / "scenes" / "checkerboard.toml")},
           "camera": {"model": "thin_lens", "width": 720, "height": 480, "sensor_width_mm": 36.0,
                      "position": [0.0, 0.0, 2.0], "look_at": [0.0, 0.0, 0.0],
                      "lens": {"focal_length_mm": 50.0, "f_number": 4.0, "focus_distance_m": 2.0}}}
    cam = validate_frame(tmp_path / "c.toml", raw).camera
    print(f"thin lens fx {cam.fx:.4f} px, fy {cam.fy:.4f} px (by hand 1025.641, rel. limit 1e-6)")
    # 7 significant digits written above
    assert cam.fx == pytest.approx(1025.641, rel=1e-6) and cam.fy == pytest.approx(1025.641, rel=1e-6)
    assert cam.K[0, 2] == 359.5 and cam.K[1, 2] == 239.5  # (W - 1) / 2, (H - 1) / 2
    raw["camera"].update(model="pinhole", focal_length_mm=50.0)
    del raw["camera"]["lens"]
    assert validate_frame(tmp_path / "c.toml", raw).camera.fx == pytest.approx(1000.0, rel=1e-12)
