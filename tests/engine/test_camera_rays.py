"""Single rays of the ``opencv_camera`` plugin against hand-written formulas.

In the style of Mitsuba's own ``src/sensors/tests/test_thinlens.py``: a given
film sample (``sample2``), aperture sample (``sample3``) and time must give
exactly the expected ray. ``OpenCVCamera.sample_ray`` is called directly with
Dr.Jit arrays of a few samples at once; nothing is rendered.

The expected rays are computed here in float64 numpy (and OpenCV), not with
:mod:`render.camera`, whose functions the plugin itself traces:

* film sample -> pixel: Mitsuba's ``sample2`` covers the film with pixel
  ``i`` spanning ``[i, i+1)`` and OpenCV puts pixel 0's centre at 0, so
  ``u = s_x W - 0.5``, ``v = s_y H - 0.5``;
* pixel -> normalised: ``(x, y, 1) = K^-1 (u, v, 1)`` (numpy's solver, skew
  honoured); with distortion the ray is checked the other way round, by
  projecting it with ``cv2.projectPoints`` back onto ``(u, v)`` (OpenCV
  distorts with K = I and K is applied by hand: ``projectPoints`` ignores
  the skew, see :func:`reproject`);
* pose: world -> camera ``X_c = R X_w + t``, centre ``C = -R^T t``, a
  camera-frame vector goes to world as ``R^T v``;
* pinhole: from ``C`` along ``R^T (x, y, 1)``;
* thin lens: the aperture point ``a = r_lens * concentric(s3)`` (Shirley and
  Chiu's concentric map, written out below), origin ``C + R^T (a_x, a_y, 0)``,
  through the point ``C + R^T s_o (x, y, 1)`` of the plane in focus;
* orthographic (``K`` affine, ``fx = fy = 1 / m``): from
  ``C + R^T ((u - cx) m, (v - cy) m, 0)`` along ``R^T (0, 0, 1)``;
* motion at ``tau`` seconds: centre ``C + v tau``, camera-to-world rotation
  ``Rot(w tau) R^T`` (``Rot`` from ``cv2.Rodrigues``: the camera turns about
  its own centre at the world-frame angular velocity ``w``);
* rolling shutter: a ray of row ``r = floor(s_y H)`` at exposure fraction
  ``t`` (Mitsuba's ``time``) has ``tau = r * line_time + t * exposure``.

Tolerances (float32 arithmetic in the plugin, float64 in the expected
values; the worst errors measured here are in brackets):

* unit ray directions: 1e-6 per component, absolute (8 float32 ulps of 1.0)
  [1.0e-7];
* ray origins: 2e-6 m per component, absolute (8 float32 ulps of the ~3 m
  world coordinates) [2.1e-7 m];
* reprojection onto the pixel through ``cv2.projectPoints``: 2e-5 px (the
  direction tolerance, 1e-6 rad, is ~1.5e-5 px at fx = 9.5 px near the image
  corners; the float32 Newton undistortion adds a few ulps of the normalised
  coordinates) [1.1e-6 px with distortion, 4.3e-7 px without];
* ray times read back from the origin of a camera translating at 10 m/s:
  1e-7 s (half the origin tolerance / speed; 1e-4 of the line time)
  [5.9e-9 s].

Negative controls show that these tolerances discriminate: the half-pixel
convention, a principal point moved by 0.25 px, leaving out the distortion, a
naive polar aperture map, a body-frame instead of a world-frame rotation and
a global instead of a rolling shutter are all missed by far more than the
tolerance.
"""

from __future__ import annotations

import dataclasses
import math

import cv2
import numpy as np
import pytest

from render.config import validate_frame
from tests.helpers import ROOT, engine

WIDTH, HEIGHT = 8, 6
FX, FY, CX, CY, SKEW = 9.5, 7.25, 3.3, 2.6, 0.35
K = np.array([[FX, SKEW, CX], [0.0, FY, CY], [0.0, 0.0, 1.0]])
RVEC = np.array([0.3, -0.5, 0.2])
R_CAM = cv2.Rodrigues(RVEC)[0]
C_CAM = np.array([1.0, 2.0, -3.0])
T_CAM = -R_CAM @ C_CAM

#: tolerances, see the module docstring
DIR_ATOL = 1e-6
ORIGIN_ATOL = 2e-6
REPROJ_TOL_PX = 2e-5
TIME_ATOL_S = 1e-7

#: film samples (sample2): pixel centres of the four corners, and points between
FILM = np.array([
    [0.5 / WIDTH, 0.5 / HEIGHT], [(WIDTH - 0.5) / WIDTH, 0.5 / HEIGHT],
    [0.5 / WIDTH, (HEIGHT - 0.5) / HEIGHT], [(WIDTH - 0.5) / WIDTH, (HEIGHT - 0.5) / HEIGHT],
    [0.3, 0.52], [0.71, 0.11], [0.04, 0.93], [0.999, 0.001], [0.0, 0.0], [0.5, 0.5],
], np.float32)
#: aperture samples (sample3): centre, the four sides' midpoints, the diagonals and a few in between
APERTURE = np.array([
    [0.5, 0.5], [1.0, 0.5], [0.5, 1.0], [0.0, 0.5], [0.5, 0.0], [0.9, 0.1],
    [0.2, 0.7], [0.75, 0.95], [0.3, 0.3], [0.62, 0.41],
], np.float32)

F_M, F_NUMBER, FOCUS_M = 0.050, 2.0, 2.0
LENS_RADIUS_M = F_M / F_NUMBER / 2.0


# ------------------------------------------------------------------ the plugin
def make_engine(camera: dict, exposure_s=None, line_time_s=None):
    """An Engine (tests.helpers.engine) on the flat-field scene with this [camera] table."""
    raw = {"scene": {"file": str(ROOT / "scenes" / "flat_field.toml")},
           "camera": {"width": WIDTH, "height": HEIGHT, "R": R_CAM.tolist(), "t": T_CAM.tolist(), **camera},
           "render": {"spp": 1, "max_depth": 1}}
    loaded = validate_frame(ROOT / "tests" / "engine" / "camera_rays.toml", raw)
    return engine(loaded, exposure_s, line_time_s)


def pinhole_keys(**extra) -> dict:
    return {"model": "pinhole", "fx": FX, "fy": FY, "cx": CX, "cy": CY, "skew": SKEW, **extra}


def thin_lens_keys(**extra) -> dict:
    return {**pinhole_keys(model="thin_lens"),
            "lens": {"focal_length_mm": F_M * 1e3, "f_number": F_NUMBER, "focus_distance_m": FOCUS_M}, **extra}


def trace(sensor, film, aperture=None, time=0.0):
    """``sensor.sample_ray`` for N samples at once.

    Returns
    -------
    origin, direction : (N, 3) float64
    time : (N,) float64
    weight : (N,) float64
        The first channel of the ray weight.
    """
    import mitsuba as mi

    film = np.asarray(film, np.float32)
    n = len(film)
    aperture = np.full((n, 2), 0.5, np.float32) if aperture is None else np.asarray(aperture, np.float32)
    times = np.broadcast_to(np.asarray(time, np.float32), (n,)).copy()
    ray, weight = sensor.sample_ray(mi.Float(times), mi.Float(np.full(n, 0.5, np.float32)),
                                    mi.Point2f(film[:, 0], film[:, 1]), mi.Point2f(aperture[:, 0], aperture[:, 1]))
    w = np.asarray(weight, np.float64)
    w = np.broadcast_to(w, (w.shape[0], n))[0]
    return (np.asarray(ray.o, np.float64).T, np.asarray(ray.d, np.float64).T,
            np.broadcast_to(np.asarray(ray.time, np.float64), (n,)), w)


# ------------------------------------------------------------------ the formulas
def film_to_pixel(film):
    """OpenCV pixel (u, v) of Mitsuba film samples: pixel i spans [i, i+1) of s * size."""
    film = np.asarray(film, np.float32).astype(np.float64)
    return film[:, 0] * WIDTH - 0.5, film[:, 1] * HEIGHT - 0.5


def normalised(u, v, K_=K):
    """(N, 3) rows (x, y, 1) = K^-1 (u, v, 1)."""
    uv1 = np.stack([u, v, np.ones_like(u)])
    return np.linalg.solve(K_, uv1).T


def unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def concentric(samples):
    """Shirley & Chiu (1997), "A low distortion map between disk and square", eq. 4-5.

    ``a = 2 s_x - 1``, ``b = 2 s_y - 1``; four regions split by the
    diagonals, in each of which ``r`` is the coordinate of larger size and
    ``phi`` goes linearly along the square's side.
    """
    out = []
    for sx, sy in np.asarray(samples, np.float32).astype(np.float64):
        a, b = 2.0 * sx - 1.0, 2.0 * sy - 1.0
        if a == 0.0 and b == 0.0:
            r, phi = 0.0, 0.0
        elif a > -b:
            if a > b:  # region 1, right
                r, phi = a, (math.pi / 4) * (b / a)
            else:  # region 2, top
                r, phi = b, (math.pi / 4) * (2.0 - a / b)
        else:
            if a < b:  # region 3, left
                r, phi = -a, (math.pi / 4) * (4.0 + b / a)
            else:  # region 4, bottom
                r, phi = -b, (math.pi / 4) * (6.0 - a / b) if b != 0.0 else 0.0
        out.append((r * math.cos(phi), r * math.sin(phi)))
    return np.array(out)


def reproject(origin, direction, rvec, tvec, K_, dist=None, depth=2.5):
    """Pixels of the points ``origin + depth * direction`` through cv2.projectPoints, (N, 2).

    ``cv2.projectPoints`` reads only fx, fy, cx and cy of its camera matrix
    (it ignores the skew K[0, 1]: with this K it is off by ``s y_d`` = 0.13 px
    at pixel (0, 0)), so OpenCV projects and distorts with K = I and the full K
    is applied here: ``(u, v, 1) = K (x_d, y_d, 1)``.
    """
    pts = origin + depth * direction
    d = np.zeros(5) if dist is None else np.asarray(dist, float)
    xy, _ = cv2.projectPoints(pts.reshape(-1, 1, 3), np.asarray(rvec, float), np.asarray(tvec, float), np.eye(3), d)
    xy = xy.reshape(-1, 2)
    return (np.concatenate([xy, np.ones((len(xy), 1))], axis=1) @ np.asarray(K_, float).T)[:, :2]


def assert_rays(origin, direction, exp_origin, exp_direction):
    np.testing.assert_allclose(origin, exp_origin, rtol=0, atol=ORIGIN_ATOL)
    np.testing.assert_allclose(direction, exp_direction, rtol=0, atol=DIR_ATOL)


# ------------------------------------------------------------------ fixtures
@pytest.fixture(scope="module")
def pinhole():
    return make_engine(pinhole_keys())


@pytest.fixture(scope="module")
def thin_lens():
    return make_engine(thin_lens_keys())


# ------------------------------------------------------------------ pinhole
def test_pinhole_rays(pinhole):
    o, d, time, weight = trace(pinhole.sensor, FILM, APERTURE, time=0.0)
    u, v = film_to_pixel(FILM)
    exp_d = unit(normalised(u, v) @ R_CAM)  # rows: R^T (x, y, 1)
    assert_rays(o, d, np.broadcast_to(C_CAM, o.shape), exp_d)
    # the pixel centre of pixel (0, 0) is (0, 0), and every ray goes back to its pixel
    np.testing.assert_allclose(reproject(o, d, RVEC, T_CAM, K)[:4], [[0, 0], [WIDTH - 1, 0], [0, HEIGHT - 1], [WIDTH - 1, HEIGHT - 1]],
                               rtol=0, atol=REPROJ_TOL_PX)
    np.testing.assert_allclose(reproject(o, d, RVEC, T_CAM, K), np.stack([u, v], axis=1), rtol=0, atol=REPROJ_TOL_PX)
    # a pinhole ignores the aperture sample; no motion: the time is passed on, the weight is 1
    o2, d2, _, _ = trace(pinhole.sensor, FILM)
    np.testing.assert_array_equal(d2, d)
    np.testing.assert_array_equal(o2, o)
    np.testing.assert_array_equal(time, 0.0)
    np.testing.assert_array_equal(weight, 1.0)


def test_negative_control_half_pixel_convention(pinhole):
    """Mitsuba's own film convention (pixel i's centre at i + 0.5) is missed by ~0.5 px."""
    o, d, _, _ = trace(pinhole.sensor, FILM)
    film = FILM.astype(np.float64)
    wrong = unit(normalised(film[:, 0] * WIDTH, film[:, 1] * HEIGHT) @ R_CAM)
    assert np.abs(d - wrong).max() > 100 * DIR_ATOL
    err_px = reproject(o, d, RVEC, T_CAM, K) - np.stack([film[:, 0] * WIDTH, film[:, 1] * HEIGHT], axis=1)
    np.testing.assert_allclose(err_px, -0.5, atol=REPROJ_TOL_PX)


def test_negative_control_shifted_principal_point(pinhole):
    """cx + 0.25 px moves every ray by exactly -0.25 px in the old camera's image (and cy likewise)."""
    sensor, cam = pinhole.sensor, pinhole.camera
    o0, d0, _, _ = trace(sensor, FILM)
    u, v = film_to_pixel(FILM)
    for shift, axis in (((0.25, 0.0), 0), ((0.0, -0.25), 1)):
        K2 = K.copy()
        K2[0, 2] += shift[0]
        K2[1, 2] += shift[1]
        try:
            sensor.configure(dataclasses.replace(cam, K=K2))
            o, d, _, _ = trace(sensor, FILM)
        finally:
            sensor.configure(cam)
        # the ray really changed, by far more than the tolerance ...
        assert np.abs(d - d0).max() > 100 * DIR_ATOL
        # ... to the expected one: the new K's ray, which the old K sees at (u, v) - shift
        assert_rays(o, d, np.broadcast_to(C_CAM, o.shape), unit(normalised(u, v, K2) @ R_CAM))
        np.testing.assert_allclose(reproject(o, d, RVEC, T_CAM, K), np.stack([u - shift[0], v - shift[1]], axis=1),
                                   rtol=0, atol=REPROJ_TOL_PX)
    # restored
    o, d, _, _ = trace(sensor, FILM)
    np.testing.assert_array_equal(d, d0)


# ------------------------------------------------------------------ distortion
DISTORTIONS = {
    # (k1, k2, p1, p2, k3): barrel with tangential terms
    "brown_conrady": [-0.18, 0.05, 0.004, -0.003, -0.01],
    # (k1, k2, p1, p2, k3, k4, k5, k6): pincushion with rational terms
    "rational": [0.12, -0.03, -0.002, 0.005, 0.004, 0.06, -0.01, 0.002],
}


@pytest.mark.parametrize("name", list(DISTORTIONS))
def test_distorted_pinhole_rays_reproject_through_opencv(name):
    dist = DISTORTIONS[name]
    keys = dict(zip(("k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6"), dist))
    e = make_engine(pinhole_keys(distortion=keys))
    o, d, _, _ = trace(e.sensor, FILM)
    u, v = film_to_pixel(FILM)
    np.testing.assert_allclose(o, np.broadcast_to(C_CAM, o.shape), rtol=0, atol=ORIGIN_ATOL)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, rtol=0, atol=DIR_ATOL)
    uv = reproject(o, d, RVEC, T_CAM, K, dist)
    err = np.abs(uv - np.stack([u, v], axis=1))
    np.testing.assert_allclose(uv, np.stack([u, v], axis=1), rtol=0, atol=REPROJ_TOL_PX)
    # negative control: the same rays without the distortion land elsewhere
    missed = np.abs(reproject(o, d, RVEC, T_CAM, K) - np.stack([u, v], axis=1)).max()
    assert missed > 0.05, missed
    print(f"{name}: largest reprojection error {err.max():.2g} px; without the distortion {missed:.3g} px")


# ------------------------------------------------------------------ thin lens
def test_concentric_map_by_hand():
    """The hand-written map: known points, and r = max(|a|, |b|) (a square's ring goes to a circle)."""
    disk = concentric(APERTURE)
    np.testing.assert_allclose(disk[:5], [[0, 0], [1, 0], [0, 1], [-1, 0], [0, -1]], atol=1e-15)
    a, b = (2.0 * APERTURE.astype(np.float64) - 1.0).T
    np.testing.assert_allclose(np.hypot(*disk.T), np.maximum(np.abs(a), np.abs(b)), atol=1e-15)
    np.testing.assert_allclose(disk[5], 0.8 * np.array([math.cos(-math.pi / 4), math.sin(-math.pi / 4)]), atol=1e-7)


def test_thin_lens_rays(thin_lens):
    sensor = thin_lens.sensor
    assert sensor.needs_aperture_sample()
    # each film sample with each aperture sample: 100 rays
    film = np.repeat(FILM, len(APERTURE), axis=0)
    aperture = np.tile(APERTURE, (len(FILM), 1))
    o, d, _, _ = trace(sensor, film, aperture)
    u, v = film_to_pixel(film)
    lens_c = LENS_RADIUS_M * concentric(aperture)
    origin_c = np.stack([lens_c[:, 0], lens_c[:, 1], np.zeros(len(film))], axis=1)
    focus_c = FOCUS_M * normalised(u, v)  # the chief ray's point on the plane z = s_o
    exp_o = origin_c @ R_CAM + C_CAM
    focus_w = focus_c @ R_CAM + C_CAM
    assert_rays(o, d, exp_o, unit(focus_w - exp_o))
    # the origin lies on the lens plane, inside the aperture disk
    oc = (o - C_CAM) @ R_CAM.T
    np.testing.assert_allclose(oc[:, 2], 0.0, atol=ORIGIN_ATOL)
    assert np.all(np.hypot(oc[:, 0], oc[:, 1]) <= LENS_RADIUS_M + ORIGIN_ATOL)
    # every ray of a pixel meets the plane in focus at its chief ray's point
    z_axis = R_CAM[2]
    s = (FOCUS_M - (o - C_CAM) @ z_axis) / (d @ z_axis)
    hit = o + s[:, None] * d
    np.testing.assert_allclose(hit, focus_w, rtol=0, atol=FOCUS_M * 1e-6 + ORIGIN_ATOL)
    # the centre of the aperture gives the pinhole ray
    centre = np.all(aperture == 0.5, axis=1)
    np.testing.assert_allclose(o[centre], np.broadcast_to(C_CAM, o[centre].shape), rtol=0, atol=ORIGIN_ATOL)
    np.testing.assert_allclose(d[centre], unit(normalised(u, v) @ R_CAM)[centre], rtol=0, atol=DIR_ATOL)


def test_negative_control_polar_aperture_map(thin_lens):
    """The naive polar map (r = sqrt(s_x), phi = 2 pi s_y) is as uniform, but puts the rays elsewhere."""
    aperture = APERTURE[1:]
    o, _, _, _ = trace(thin_lens.sensor, np.repeat(FILM[4:5], len(aperture), axis=0), aperture)
    a = aperture.astype(np.float64)
    polar = np.sqrt(a[:, 0])[:, None] * np.stack([np.cos(2 * np.pi * a[:, 1]), np.sin(2 * np.pi * a[:, 1])], axis=1)
    origin_c = np.concatenate([LENS_RADIUS_M * polar, np.zeros((len(a), 1))], axis=1)
    assert np.abs(o - (origin_c @ R_CAM + C_CAM)).max() > 1000 * ORIGIN_ATOL


# ------------------------------------------------------------------ orthographic
def test_orthographic_rays():
    m, cx, cy = 0.05, 3.7, 2.2
    e = make_engine({"model": "orthographic", "metres_per_pixel": m, "cx": cx, "cy": cy})
    o, d, _, _ = trace(e.sensor, FILM, APERTURE)
    u, v = film_to_pixel(FILM)
    origin_c = np.stack([(u - cx) * m, (v - cy) * m, np.zeros_like(u)], axis=1)
    assert_rays(o, d, origin_c @ R_CAM + C_CAM, np.broadcast_to(R_CAM[2], d.shape))
    # the camera frame of the origins: x right and y down by m per pixel, on the plane z = 0
    oc = (o - C_CAM) @ R_CAM.T
    np.testing.assert_allclose(oc[:, 0] / m + cx, u, rtol=0, atol=ORIGIN_ATOL / m)
    np.testing.assert_allclose(oc[:, 1] / m + cy, v, rtol=0, atol=ORIGIN_ATOL / m)


# ------------------------------------------------------------------ motion
VELOCITY = np.array([0.8, -0.3, 1.5])  # m/s, world
OMEGA_DPS = np.array([30.0, -60.0, 90.0])  # deg/s, world
EXPOSURE_S = 0.5  # long, so that the camera turns by up to ~60 degrees over the frame
TIMES = np.array([0.0, 0.25, 0.5, 0.8, 1.0], np.float32)


def moving_pose(tau):
    """Centre and camera-to-world rotation at tau seconds: C + v tau, Rot(w tau) R^T."""
    rot = cv2.Rodrigues(np.radians(OMEGA_DPS) * tau)[0]
    return C_CAM + VELOCITY * tau, rot @ R_CAM.T


@pytest.mark.parametrize("model", ["pinhole", "thin_lens"])
def test_camera_motion(model):
    keys = thin_lens_keys() if model == "thin_lens" else pinhole_keys()
    keys["motion"] = {"linear_velocity_mps": VELOCITY.tolist(), "angular_velocity_dps": OMEGA_DPS.tolist()}
    e = make_engine(keys, exposure_s=EXPOSURE_S, line_time_s=0.0)
    film = np.tile(FILM, (len(TIMES), 1))
    aperture = np.tile(APERTURE, (len(TIMES), 1))
    times = np.repeat(TIMES, len(FILM))
    o, d, t_ray, weight = trace(e.sensor, film, aperture, times)
    u, v = film_to_pixel(film)
    lens_c = LENS_RADIUS_M * concentric(aperture) if model == "thin_lens" else np.zeros((len(film), 2))
    origin_c = np.concatenate([lens_c, np.zeros((len(film), 1))], axis=1)
    target_c = FOCUS_M * normalised(u, v) if model == "thin_lens" else normalised(u, v)
    exp_o, exp_d, body_d = [], [], []
    for i, tau in enumerate(times.astype(np.float64) * EXPOSURE_S):
        centre, c2w = moving_pose(tau)
        exp_o.append(centre + c2w @ origin_c[i])
        exp_d.append(c2w @ (target_c[i] - origin_c[i]))
        # negative control: the angular velocity taken in the camera's own frame
        body_d.append(R_CAM.T @ cv2.Rodrigues(np.radians(OMEGA_DPS) * tau)[0] @ (target_c[i] - origin_c[i]))
    assert_rays(o, d, np.array(exp_o), unit(exp_d))
    np.testing.assert_array_equal(t_ray, times)  # Mitsuba's time stays the exposure fraction
    np.testing.assert_array_equal(weight, 1.0)
    late = times > 0
    assert np.abs(d - unit(body_d))[late].max() > 100 * DIR_ATOL
    # at the start of the frame the camera is where its pose says
    start = times == 0
    np.testing.assert_allclose(d[start], unit((target_c - origin_c) @ R_CAM)[start], rtol=0, atol=DIR_ATOL)


# ------------------------------------------------------------------ rolling shutter
LINE_TIME_S = 1e-3
RS_EXPOSURE_S = 4e-3
RS_SPEED = np.array([10.0, 0.0, 0.0])  # m/s: the time shows in the origin, 1 cm per ms


def test_rolling_shutter_row_times():
    keys = pinhole_keys(motion={"linear_velocity_mps": RS_SPEED.tolist(), "angular_velocity_dps": OMEGA_DPS.tolist()})
    e = make_engine(keys, exposure_s=RS_EXPOSURE_S, line_time_s=LINE_TIME_S)
    # every row, at its top and bottom edge and in between, and at several exposure fractions
    rows = np.arange(HEIGHT)
    film, times = [], []
    for frac_y in (0.02, 0.5, 0.98):
        for t in TIMES:
            for r in rows:
                film.append([(r * 1.7 % WIDTH + 0.5) / WIDTH, (r + frac_y) / HEIGHT])
                times.append(t)
    film, times = np.array(film, np.float32), np.array(times, np.float32)
    o, d, t_ray, weight = trace(e.sensor, film, time=times)
    row = np.floor(film[:, 1].astype(np.float64) * HEIGHT)
    assert set(row) == set(rows)
    tau = row * LINE_TIME_S + times.astype(np.float64) * RS_EXPOSURE_S
    # the time, read back from the translating centre
    tau_seen = (o - C_CAM) @ RS_SPEED / (RS_SPEED @ RS_SPEED)
    np.testing.assert_allclose(tau_seen, tau, rtol=0, atol=TIME_ATOL_S)
    # and the whole ray at that time
    u, v = film_to_pixel(film)
    exp_d = []
    for i in range(len(film)):
        rot = cv2.Rodrigues(np.radians(OMEGA_DPS) * tau[i])[0]
        exp_d.append(rot @ R_CAM.T @ normalised(u[i:i + 1], v[i:i + 1])[0])
    assert_rays(o, d, C_CAM + np.outer(tau, RS_SPEED), unit(exp_d))
    np.testing.assert_array_equal(t_ray, times)
    np.testing.assert_array_equal(weight, 1.0)  # the whole frame is one slice
    # negative control: a global shutter (tau = t * exposure) misses every row but the first by r line times
    global_tau = times.astype(np.float64) * RS_EXPOSURE_S
    np.testing.assert_allclose(tau_seen - global_tau, row * LINE_TIME_S, rtol=0, atol=TIME_ATOL_S)
    assert np.abs(tau_seen - global_tau)[row > 0].min() > 1000 * TIME_ATOL_S
