"""Rendered fisheye frames against ``cv2.fisheye``: point sources, the image circle, calibration.

Point sources. Twelve small emissive spheres are rendered through the real
pipeline (config -> CameraModel -> Mitsuba with our sensor) by a fisheye with
fx != fy, an off-centre principal point, skew (OpenCV's ``alpha``), all four
``k1..k4`` and a rotated pose, at 3 to 95 degrees off the axis. The lens's
image circle is 200 degrees, so that a sphere centred 95 degrees off the
axis (the edge of a 190-degree lens) is imaged whole. Reference: the
sphere's silhouette (the cone of directions it fills, 720 points around its
rim) projected with ``cv2.fisheye.projectPoints`` using the frame's JSON
``K``, ``dist``, ``R``, ``t`` (``alpha = K[0][1] / K[0][0]``); the centroid of
that curve's area is where the radiance-weighted centroid of the rendered
sphere must lie, within 0.1 px (the acceptance criterion). OpenCV projects
through ``X / Z`` and so mirrors directions beyond 90 degrees
(tests/camera/test_fisheye.py shows it); rim points from 89.9 degrees on are
projected with the Kannala-Brandt formula written out in that test, which
equals OpenCV's to 1e-12 px wherever OpenCV is defined. How far that centroid lies from the
projection of the sphere's centre (the fisheye's curvature over the 3.4
degree wide sphere) is printed too; it is what a point source of zero size
would remove.

Error budget for 0.1 px: pixel discretisation of a 4-7 px wide image (the
centroid puts each pixel's covered area at its centre: ~0.015 px, as for
the pinhole spheres of test_projection_render.py), Monte Carlo noise of the
edge pixels at 64 spp (~0.005 px), float32 rays (1e-4 px), the rim polygon
(720 points: 1e-5 px).

The image circle. A camera inside a two-sided white sphere lit by a point
light at the camera: every pixel inside the circle sees the sphere (id 1,
distance = its radius, Z = radius cos(theta), negative beyond 90 degrees,
docs/ground_truth.md), every pixel outside is black, id 0, Z and distance
+inf.

Calibration. ``cv2.fisheye.calibrate`` on 10 rendered views of a 7 x 5
chessboard (60 mm squares) by a 190-degree fisheye (320 x 320, 16 spp), its
corners found by ``cv2.findChessboardCornersSB`` and refined by
``cv2.cornerSubPix`` (window 0.4 x the corner spacing), must recover fx, fy
within 0.3 % and cx, cy within 0.5 px (acceptance). k1..k4 are strongly
correlated (each is a power series term of one radial curve), so they are
judged by what the views determine: the standard errors of the fit
(``sigma^2 (J^T J)^-1`` with ``J`` the Jacobian of ``cv2.fisheye.projectPoints``
in all intrinsics and the 10 poses, ``sigma`` the residual), each k within 3
standard errors of the truth and the four jointly within the 99.9 % chi-square
bound, and the recovered radial curve ``fx theta_d(theta)`` within 0.1 px
of the true one over the angles the corners cover.
"""

from __future__ import annotations

import copy
import math

import cv2
import numpy as np
import pytest

from render.config import validate_frame
from render.seeds import FrameSeeds
from tests.camera.test_fisheye import kannala_brandt  # the formula by hand, for rim points beyond 90 degrees
from tests.engine.test_calibration import board_grid
from tests.helpers import ROOT, engine

# ------------------------------------------------------------------ point sources
WIDTH = HEIGHT = 256
CAMERA = {"model": "fisheye", "width": WIDTH, "height": HEIGHT, "fx": 68.0, "fy": 67.3, "cx": 127.4, "cy": 128.9, "skew": 0.6,
          "image_circle_deg": 200.0, "distortion": {"k1": 0.021, "k2": -0.0042, "k3": 0.0006, "k4": -0.00004}}
SPP = 64
CENTROID_TOL_PX = 0.1
#: angular radius of the spheres (rad): 4.3 px across on the axis, 4.4 x 7 px at 95 degrees
ALPHA = 0.03
#: (degrees off the axis, azimuth degrees, distance m)
SOURCES = [(3, 20, 1.5), (15, 200, 2.0), (30, 45, 1.2), (45, 110, 2.5), (60, 300, 1.8), (70, 160, 1.4),
           (80, 20, 2.2), (86, 250, 1.6), (90, 75, 2.0), (92, 330, 1.3), (95, 130, 1.7), (95, 210, 2.4)]
POSITION = np.array([0.3, 1.1, -0.4])
ROTATION = cv2.Rodrigues(np.array([0.3, -0.5, 0.2]))[0]  # world -> camera


def camera_frame_centres():
    t, a = np.radians([s[0] for s in SOURCES]), np.radians([s[1] for s in SOURCES])
    d = np.stack([np.sin(t) * np.cos(a), np.sin(t) * np.sin(a), np.cos(t)], axis=1)
    return d * np.array([s[2] for s in SOURCES])[:, None]


def world_centres():
    return camera_frame_centres() @ ROTATION + POSITION  # X_w = R^T X_c + C


@pytest.fixture(scope="module")
def sources_scene(tmp_path_factory):
    path = tmp_path_factory.mktemp("fisheye_sources") / "sources.toml"
    radii = [s[2] * math.sin(ALPHA) for s in SOURCES]
    path.write_text("".join(f"""
[[objects]]
name = "s{i}"
shape = "sphere"
radius = {r!r}
position = [{float(p[0])!r}, {float(p[1])!r}, {float(p[2])!r}]
emitter = {{ radiance = [1.0, 1.0, 1.0] }}
""" for i, (p, r) in enumerate(zip(world_centres(), radii))))
    return path


def load_sources(scene_file):
    t = -ROTATION @ POSITION
    raw = {"scene": {"file": str(scene_file)},
           "camera": {**copy.deepcopy(CAMERA), "R": ROTATION.tolist(), "t": t.tolist()},
           "render": {"spp": SPP, "max_depth": 1}}
    return validate_frame(scene_file.parent / "fisheye.toml", raw)


def reference_pixels(points_w, js):
    """cv2.fisheye.projectPoints with the JSON's K, dist, R, t; the formula from 89.9 degrees on.

    OpenCV mirrors directions behind the camera plane (Z < 0), and its
    ``X / Z`` loses precision as Z goes to 0.
    """
    K, D, R, t = (np.asarray(js[k], float) for k in ("K", "dist", "R", "t"))
    rvec, _ = cv2.Rodrigues(R)
    out = cv2.fisheye.projectPoints(np.asarray(points_w, float).reshape(-1, 1, 3), rvec, t, K, D, alpha=K[0, 1] / K[0, 0])[0][:, 0]
    Pc = points_w @ R.T + t
    behind = Pc[:, 2] <= math.cos(math.radians(89.9)) * np.linalg.norm(Pc, axis=1)
    out[behind] = kannala_brandt(Pc[behind], K, D)
    return out


def silhouette_centroid(centre_w, radius, js, n=720):
    """Area centroid of the image of a sphere: its rim cone projected, then the shoelace formula."""
    C = -np.asarray(js["R"]).T @ np.asarray(js["t"])
    c = centre_w - C
    d = np.linalg.norm(c)
    c = c / d
    alpha = math.asin(radius / d)
    e1 = np.cross(c, [0.3, 0.5, 0.8])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(c, e1)
    phi = np.linspace(0, 2 * np.pi, n, endpoint=False)[:, None]
    rim = C + math.cos(alpha) * c + math.sin(alpha) * (np.cos(phi) * e1 + np.sin(phi) * e2)
    p = reference_pixels(rim, js)
    x, y = p[:, 0], p[:, 1]
    x1, y1 = np.roll(x, -1), np.roll(y, -1)
    cross = x * y1 - x1 * y
    area = cross.sum() / 2
    return np.array([((x + x1) * cross).sum(), ((y + y1) * cross).sum()]) / (6 * area), p


def test_point_sources_land_where_cv2_fisheye_projects_them(sources_scene):
    loaded = load_sources(sources_scene)
    cam = loaded.camera
    js = cam.to_json()
    renderer = engine(loaded)
    counts = renderer.pass_counts(SPP)
    lum = renderer.radiance(counts, FrameSeeds(0).mitsuba(len(counts))).mean(axis=2)
    gt = renderer.ground_truth()
    radii = [s[2] * math.sin(ALPHA) for s in SOURCES]
    centres = world_centres()
    # the test's own geometry: the poses really are 3..95 degrees off the camera's axis
    Pc = centres @ np.asarray(js["R"]).T + np.asarray(js["t"])
    theta = np.degrees(np.arccos(Pc[:, 2] / np.linalg.norm(Pc, axis=1)))
    assert np.allclose(theta, [s[0] for s in SOURCES], atol=1e-9)
    errors, shifts, boxes = [], [], []
    for centre, radius in zip(centres, radii):
        ref, rim = silhouette_centroid(centre, radius, js)
        lo, hi = np.floor(rim.min(axis=0)).astype(int) - 2, np.ceil(rim.max(axis=0)).astype(int) + 2
        assert np.all(lo >= 0) and np.all(hi < [WIDTH, HEIGHT])
        vv, uu = np.mgrid[lo[1]:hi[1] + 1, lo[0]:hi[0] + 1]
        w = lum[vv, uu]
        measured = np.array([(w * uu).sum(), (w * vv).sum()]) / w.sum()
        errors.append(np.hypot(*(measured - ref)))
        shifts.append(np.hypot(*(ref - reference_pixels(centre[None], js)[0])))
        boxes.append((lo, hi, w.sum()))
        assert gt["id"][int(round(measured[1])), int(round(measured[0]))] == len(errors)
    errors = np.array(errors)
    print(f"fisheye point sources vs cv2.fisheye.projectPoints (3-95 deg off axis): largest error {errors.max():.4f} px, "
          f"mean {errors.mean():.4f} px (limit {CENTROID_TOL_PX} px); beyond 90 deg: {errors[theta > 90].max():.4f} px; "
          f"silhouette centroid vs projected centre: up to {max(shifts):.3f} px")
    assert errors.max() < CENTROID_TOL_PX, errors
    # all the light is in the boxes: no sphere is missing or misplaced
    assert sum(b[2] for b in boxes) == pytest.approx(lum.sum(), rel=1e-6)


# ------------------------------------------------------------------ the kernel's rays
def sample_rays(sensor, u, v, width, height):
    """``sensor.sample_ray`` at OpenCV pixel positions: world origin, direction, weight, maxt (float64)."""
    import mitsuba as mi

    n = u.size
    film = mi.Point2f(((u.ravel() + 0.5) / width).astype(np.float32), ((v.ravel() + 0.5) / height).astype(np.float32))
    half = mi.Point2f(np.full(n, 0.5, np.float32), np.full(n, 0.5, np.float32))
    ray, weight = sensor.sample_ray(mi.Float(np.zeros(n, np.float32)), mi.Float(np.full(n, 0.5, np.float32)), film, half)
    w = np.broadcast_to(np.asarray(weight, np.float64), (3, n))[0]
    maxt = np.broadcast_to(np.asarray(ray.maxt, np.float64), (n,))
    return np.asarray(ray.o, np.float64).T, np.asarray(ray.d, np.float64).T, w, maxt


@pytest.mark.parametrize("distorted", [True, False], ids=["k1..k4", "equidistant"])
def test_kernel_rays_are_the_numpy_geometry(sources_scene, distorted):
    """The traced ray generator (float32, Dr.Jit) against render.camera.projection.pixel_rays (float64, numpy).

    With all k = 0 the kernel has no Newton inverse (``theta = theta_d``).
    """
    from render.camera.projection import pixel_rays

    loaded = load_sources(sources_scene)
    if not distorted:
        raw = copy.deepcopy(loaded.raw)
        raw["camera"]["distortion"] = {}
        loaded = validate_frame(loaded.path, raw)
    cam = loaded.camera
    assert cam.has_distortion == distorted
    renderer = engine(loaded)
    u, v = np.meshgrid(np.linspace(-0.5, WIDTH - 0.5, 61), np.linspace(-0.5, HEIGHT - 0.5, 59))
    o, d, w, maxt = sample_rays(renderer.sensor, u, v, WIDTH, HEIGHT)
    ref = pixel_rays(u.ravel(), v.ravel(), cam.K, cam.dist, model="fisheye")
    theta = np.degrees(np.arccos(np.clip(ref[:, 2], -1, 1)))
    inside = theta <= 100.0
    assert inside.sum() > 1500 and (~inside).sum() > 300
    err = np.abs(d[inside] - ref[inside] @ cam.R).max()  # camera -> world: R^T d
    print(f"fisheye kernel rays vs numpy: largest direction difference {err:.2e} inside the circle (float32)")
    assert err < 2e-5
    assert np.allclose(o, cam.centre, atol=1e-6)
    assert np.all(w[inside] == 1.0) and np.all(w[~inside] == 0.0)
    assert np.all(maxt[~inside] == 0.0) and np.all(maxt[inside] > 1e30)


# ------------------------------------------------------------------ the image circle
ENCLOSURE = """
[[objects]]
name = "enclosure"
shape = "sphere"
radius = 3.0
position = [0.2, 1.0, -0.5]
material = { type = "diffuse", color = [0.5, 0.5, 0.5], two_sided = true }

[[lights]]
type = "point"
position = [0.2, 1.0, -0.5]
intensity = [10.0, 10.0, 10.0]
"""


def test_outside_the_image_circle_is_black_background(tmp_path):
    (tmp_path / "enclosure.toml").write_text(ENCLOSURE)
    raw = {"scene": {"file": str(tmp_path / "enclosure.toml")},
           "camera": {"model": "fisheye", "width": 96, "height": 80, "fx": 26.0, "fy": 25.5, "cx": 48.3, "cy": 39.1, "skew": 0.3,
                      "image_circle_deg": 190.0, "distortion": {"k1": 0.02, "k2": -0.004},
                      "position": [0.2, 1.0, -0.5], "look_at": [1.0, 1.3, -0.2]},
           "render": {"spp": 4, "max_depth": 2}}
    loaded = validate_frame(tmp_path / "circle.toml", raw)
    cam = loaded.camera
    renderer = engine(loaded)
    counts = renderer.pass_counts(4)
    img = renderer.radiance(counts, FrameSeeds(0).mitsuba(len(counts)))
    gt = renderer.ground_truth()
    from render.camera.projection import pixel_rays

    def theta_deg(u, v):
        d = pixel_rays(u, v, cam.K, cam.dist, model="fisheye")
        return np.degrees(np.arccos(np.clip(d[..., 2], -1, 1))), d

    u, v = np.meshgrid(np.arange(96.0), np.arange(80.0))
    theta, d = theta_deg(u, v)
    # a pixel is wholly outside (inside) when its centre and its 4 corners are
    corners = [theta_deg(u + du, v + dv)[0] for du in (-0.5, 0.5) for dv in (-0.5, 0.5)]
    outside = np.all([c > 95.0 for c in corners], axis=0)
    inside = np.all([c < 95.0 for c in corners], axis=0)
    centre_out = theta > 95.0
    assert outside.sum() > 500 and inside.sum() > 4000 and (theta[inside] > 90).any()
    assert np.all(img[outside] == 0.0)
    assert np.all(img[inside] > 0.01)
    assert np.all(gt["id"][centre_out] == 0) and np.all(np.isinf(gt["Z"][centre_out])) and np.all(np.isinf(gt["distance"][centre_out]))
    assert np.all(gt["normal"][centre_out] == 0.0)
    lit = ~centre_out
    assert np.all(gt["id"][lit] == 1)
    assert np.allclose(gt["distance"][lit], 3.0, rtol=1e-5)
    # Z is camera-frame z: 3 cos(theta), negative beyond 90 degrees
    z_expected = 3.0 * d[..., 2]
    assert np.abs(gt["Z"][lit] - z_expected[lit]).max() < 1e-4
    assert (gt["Z"][lit] < 0).sum() > 100


# ------------------------------------------------------------------ calibration
CAL_SIZE = 320
CAL_INTRINSICS = {"fx": 100.0, "fy": 99.3, "cx": 161.2, "cy": 157.6}
CAL_DIST = {"k1": 0.03, "k2": -0.008, "k3": 0.0015, "k4": -0.0002}
CAL_SPP = 16
CAL_BOARD = {"inner_corners": [7, 5], "square_m": 0.06}
#: (azimuth deg, elevation deg, distance m, look_at x, y m, roll deg), as in
#: test_calibration.py: the camera on a sphere around the board, looking past
#: it so that the board lies 0 to 87 degrees off the axis
CAL_POSES = [
    (-20, 10, 0.40, 0.25, 0.0, 0), (25, -10, 0.40, -0.3, 0.05, 10), (0, 30, 0.38, 0.0, -0.3, -10),
    (0, -30, 0.40, 0.1, 0.3, 20), (35, 15, 0.45, 0.45, 0.1, -20), (-35, -15, 0.42, -0.45, -0.15, 30),
    (10, 5, 0.32, 0.0, 0.0, 5), (-10, -5, 0.36, 0.3, -0.25, -30), (40, 0, 0.40, 0.0, 0.0, 45),
    (-40, 20, 0.40, 0.0, 0.35, -45),
]
#: chi-square with 4 degrees of freedom, 99.9 %
CHI2_4_999 = 18.467


def cal_camera_keys(az_deg, el_deg, distance_m, lx, ly, roll_deg):
    az, el, roll = (math.radians(a) for a in (az_deg, el_deg, roll_deg))
    position = distance_m * np.array([math.sin(az) * math.cos(el), math.sin(el), math.cos(az) * math.cos(el)])
    return {"position": position.tolist(), "look_at": [lx, ly, 0.0], "up": [math.sin(roll), math.cos(roll), 0.0]}


def load_view(pose, tmp_path):
    raw = {"scene": {"file": str(ROOT / "scenes" / "checkerboard.toml"), "objects": {"board": dict(CAL_BOARD)}},
           "camera": {"model": "fisheye", "width": CAL_SIZE, "height": CAL_SIZE, **CAL_INTRINSICS, "image_circle_deg": 190.0,
                      "distortion": dict(CAL_DIST), **cal_camera_keys(*pose)},
           "render": {"spp": CAL_SPP, "max_depth": 2}}
    return validate_frame(tmp_path / "fisheye_calibration.toml", copy.deepcopy(raw))


def grid_orderings(cols, rows):
    """OpenCV may list the grid from any corner (see test_calibration.py)."""
    idx = np.arange(rows * cols).reshape(rows, cols)
    return [idx.ravel(), idx[::-1, ::-1].ravel(), idx[::-1, :].ravel(), idx[:, ::-1].ravel()]


@pytest.fixture(scope="module")
def calibration_views(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("fisheye_calibration")
    first = load_view(CAL_POSES[0], tmp)
    board = first.scene.object("board")
    cols, rows = board.inner_corners
    renderer = engine(first)
    views = []
    for i, pose in enumerate(CAL_POSES):
        cam = load_view(pose, tmp).camera
        renderer.set_camera(cam)
        counts = renderer.pass_counts(CAL_SPP)
        grey = renderer.radiance(counts, FrameSeeds(0, i).mitsuba(len(counts))).mean(axis=2)
        ok, corners = cv2.findChessboardCornersSB(np.clip(grey * 240.0, 0, 255).astype(np.uint8), (cols, rows))
        assert ok, f"view {i}: chessboard not found"
        grid = corners.reshape(rows, cols, 2)
        spacing = min(np.linalg.norm(np.diff(grid, axis=0), axis=2).min(), np.linalg.norm(np.diff(grid, axis=1), axis=2).min())
        win = max(2, int(0.4 * spacing))
        crit = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 100, 1e-4)
        corners = cv2.cornerSubPix(grey.astype(np.float32), corners, (win, win), (-1, -1), crit).reshape(-1, 2)
        views.append((cam, corners))
    return board, views


def test_fisheye_chessboard_corners_are_where_cv2_fisheye_projects_them(calibration_views):
    board, views = calibration_views
    cols, rows = board.inner_corners
    largest, rms, thetas = [], [], []
    for cam, corners in views:
        js = cam.to_json()
        ref = reference_pixels(board.chessboard_corners(), js)
        err = min((np.linalg.norm(corners - ref[o], axis=1) for o in grid_orderings(cols, rows)), key=lambda e: e.max())
        largest.append(err.max())
        rms.append(np.sqrt((err ** 2).mean()))
        Pc = board.chessboard_corners() @ cam.R.T + cam.t
        thetas.append(np.degrees(np.arccos(Pc[:, 2] / np.linalg.norm(Pc, axis=1))))
    thetas = np.concatenate(thetas)
    print(f"fisheye chessboard corners vs cv2.fisheye.projectPoints over {len(views)} views ({thetas.min():.0f}-{thetas.max():.0f} deg "
          f"off axis): largest {max(largest):.3f} px, RMS up to {max(rms):.3f} px")
    assert thetas.max() > 80.0  # the views reach far out into the field
    assert max(largest) < 0.35 and max(rms) < 0.15


def fit_covariance(obj, img, K, D, rvecs, tvecs):
    """Standard errors of (fx, fy, cx, cy, k1..k4): sigma^2 (J^T J)^-1 over all intrinsics and poses.

    ``J`` by central differences of ``cv2.fisheye.projectPoints``; ``sigma``
    from the residual with the fit's degrees of freedom. Returns the 8x8
    covariance block of the intrinsics and the residual RMS (px).
    """
    n = len(obj)
    p0 = np.r_[K[0, 0], K[1, 1], K[0, 2], K[1, 2], D.ravel(), np.concatenate([np.r_[r.ravel(), t.ravel()] for r, t in zip(rvecs, tvecs)])]

    def residual(p):
        Kp = np.array([[p[0], 0.0, p[2]], [0.0, p[1], p[3]], [0.0, 0.0, 1.0]])
        return np.concatenate([(cv2.fisheye.projectPoints(obj[i], p[8 + 6 * i:11 + 6 * i], p[11 + 6 * i:14 + 6 * i], Kp, p[4:8])[0] - img[i]).ravel()
                               for i in range(n)])

    r0 = residual(p0)
    J = np.empty((r0.size, p0.size))
    for j in range(p0.size):
        h = 1e-6 * max(1.0, abs(p0[j]))
        up, down = p0.copy(), p0.copy()
        up[j] += h
        down[j] -= h
        J[:, j] = (residual(up) - residual(down)) / (2 * h)
    s2 = (r0 ** 2).sum() / (r0.size - p0.size)
    return s2 * np.linalg.inv(J.T @ J)[:8, :8], math.sqrt((r0 ** 2).mean())


def test_cv2_fisheye_calibrate_recovers_the_lens(calibration_views):
    board, views = calibration_views
    grid = board_grid(board).reshape(-1, 1, 3)
    obj = [grid.astype(np.float64)] * len(views)
    img = [c.reshape(-1, 1, 2).astype(np.float64) for _, c in views]
    assert len(img) == 10
    K0 = np.array([[90.0, 0.0, CAL_SIZE / 2], [0.0, 90.0, CAL_SIZE / 2], [0.0, 0.0, 1.0]])  # a rough guess, not the truth
    flags = cv2.fisheye.CALIB_RECOMPUTE_EXTRINSIC | cv2.fisheye.CALIB_FIX_SKEW
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-12)
    rms, K, D, rvecs, tvecs = cv2.fisheye.calibrate(obj, img, (CAL_SIZE, CAL_SIZE), K0, np.zeros(4), flags=flags, criteria=crit)
    D = D.ravel()
    true = views[0][0]
    k_true = np.array([CAL_DIST[n] for n in ("k1", "k2", "k3", "k4")])
    cov, res_rms = fit_covariance(obj, img, K, D, rvecs, tvecs)
    sd = np.sqrt(np.diag(cov))
    z = (D - k_true) / sd[4:]
    dk = D - k_true
    mahalanobis = float(dk @ np.linalg.solve(cov[4:, 4:], dk))
    # the radial curve the corners determine: fx theta_d(theta) over the angles they cover
    thetas = max(np.degrees(np.arccos((board.chessboard_corners() @ c.R.T + c.t)[:, 2] / np.linalg.norm(board.chessboard_corners() @ c.R.T + c.t, axis=1))).max()
                 for c, _ in views)
    th = np.linspace(0.0, math.radians(thetas), 400)

    def radial(f, k):
        return f * th * (1 + k[0] * th**2 + k[1] * th**4 + k[2] * th**6 + k[3] * th**8)

    curve = max(np.abs(radial(K[0, 0], D) - radial(true.fx, k_true)).max(), np.abs(radial(K[1, 1], D) - radial(true.fy, k_true)).max())
    print(f"cv2.fisheye.calibrate on 10 views: rms {rms:.4f} px; fx {K[0, 0]:.3f} (true {true.fx}, {100 * (K[0, 0] / true.fx - 1):+.3f} %), "
          f"fy {K[1, 1]:.3f} (true {true.fy}, {100 * (K[1, 1] / true.fy - 1):+.3f} %; limit 0.3 %), "
          f"cx {K[0, 2]:.3f} (true {true.K[0, 2]}), cy {K[1, 2]:.3f} (true {true.K[1, 2]}; limit 0.5 px); "
          f"k1..k4 {np.round(D, 5).tolist()} (true {k_true.tolist()}), standard errors {np.round(sd[4:], 5).tolist()}, "
          f"z {np.round(z, 2).tolist()} (limit 3), joint chi2 {mahalanobis:.2f} (limit {CHI2_4_999}); "
          f"radial curve within {curve:.4f} px of the truth up to {thetas:.0f} deg (limit 0.1 px); residual rms {res_rms:.4f} px")
    assert K[0, 0] == pytest.approx(true.fx, rel=3e-3) and K[1, 1] == pytest.approx(true.fy, rel=3e-3)
    assert abs(K[0, 2] - true.K[0, 2]) < 0.5 and abs(K[1, 2] - true.K[1, 2]) < 0.5
    assert np.all(np.abs(z) < 3.0), z
    assert mahalanobis < CHI2_4_999
    assert curve < 0.1
    assert thetas > 80.0
