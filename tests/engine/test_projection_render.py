"""Rendered projection against ``cv2.projectPoints``.

Twelve small emissive spheres at known world points are rendered through
the real pipeline (config -> CameraModel -> Mitsuba with our sensor) by a
camera with fx != fy, an off-centre principal point and a rotated and
translated pose, given once as R, t and once as position / look_at, then
again with Brown-Conrady distortion and with skew. The radiance-weighted
centroid of each sphere's image must lie within 0.1 px of where OpenCV
projects its centre, and the ground-truth instance mask must cover it.

Error budget for the 0.1 px tolerance (the acceptance criterion), for these
spheres (radius 2.5 cm at 2.7-3.9 m, images 3.7-5.3 px wide):

* perspective: a sphere's pinhole image is an ellipse whose centre is not
  the projection of the sphere's centre. For a sphere of angular radius
  alpha seen at angle theta off the axis the ellipse spans tan(theta -+
  alpha), so its centre moves outwards by about fx alpha^2 tan(theta)
  sec^2(theta), i.e. relative to the offset from the principal point by
  (r / z)^2 sec^2(theta) ~ 1e-4. The test computes the exact centre of that
  ellipse (the conic (p.c)^2 = cos^2(alpha) |p|^2): at most 0.0098 px here,
  checked below 0.015 px;
* pixel discretisation: a pixel's value is the disc's area inside it, and
  the centroid puts that area at the pixel centre; for a 4 px disc this
  leaves up to ~0.015 px (measured at 512 spp after removing the perspective
  shift). Sub-pixel spheres would be much worse (~0.06 px at 2 px wide);
* Monte Carlo noise of the edge pixels' coverage at 64 spp: ~0.005 px.

Measured here: largest centroid error 0.024 px without distortion, 0.020 px
with it, 0.020 px with skew (mean 0.011 px in each case).
"""

from __future__ import annotations

import copy

import cv2
import numpy as np
import pytest

from render.config import validate_frame
from render.seeds import FrameSeeds
from tests.helpers import engine

WIDTH, HEIGHT = 320, 240
RADIUS_M = 0.025
SPP = 64
#: acceptance criterion (issue 2); the budget is in the module docstring
CENTROID_TOL_PX = 0.1
#: half-size of the window summed around each sphere (px): the ~4 px image
#: plus a margin of empty pixels
WINDOW = 6
TARGET = np.array([0.1, 0.2, 0.0])
INTRINSICS = {"fx": 300.0, "fy": 285.0, "cx": 171.3, "cy": 112.8}
DISTORTION = {"k1": -0.25, "k2": 0.08, "p1": 0.002, "p2": -0.0015, "k3": -0.01}


def sphere_centres() -> np.ndarray:
    """12 world points on a jittered 4 x 3 grid, alternately 0.4 m in front and behind (m)."""
    gx, gy = np.meshgrid(np.linspace(-1.1, 1.1, 4), np.linspace(-0.7, 0.7, 3))
    jitter = np.random.default_rng(5).uniform(-0.08, 0.08, (12, 3))
    return np.stack([gx.ravel(), gy.ravel(), np.tile([0.4, -0.4], 6)], axis=1) + jitter + TARGET


def rt_pose() -> dict:
    """A pose given as R, t: rotated about a skew axis, 3.2 m from the target."""
    R, _ = cv2.Rodrigues(np.array([0.12, -0.25, 0.08]))
    centre = TARGET - 3.2 * R[2]  # R's third row is the optical axis in world
    return {"R": R.tolist(), "t": (-R @ centre).tolist()}


LOOK_AT_POSE = {"position": [1.2, 0.8, 3.0], "look_at": TARGET.tolist(), "up": [0.1, 1.0, 0.0]}


@pytest.fixture(scope="module")
def scene_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("spheres") / "spheres.toml"
    text = "".join(
        f"""
[[objects]]
name = "s{i}"
shape = "sphere"
radius = {RADIUS_M}
position = [{float(p[0])!r}, {float(p[1])!r}, {float(p[2])!r}]
emitter = {{ radiance = [1.0, 1.0, 1.0] }}
""" for i, p in enumerate(sphere_centres()))
    path.write_text(text)
    return path


def load(scene_file, **camera):
    raw = {"scene": {"file": str(scene_file)},
           "camera": {"width": WIDTH, "height": HEIGHT, **INTRINSICS, **copy.deepcopy(camera)},
           # max_depth 1: only the emitters seen directly, nothing else in the scene
           "render": {"spp": SPP, "max_depth": 1}}
    return validate_frame(scene_file.parent / "projection.toml", raw)


def render(renderer, cam):
    renderer.set_camera(cam)
    counts = renderer.pass_counts(SPP)
    image = renderer.radiance(counts, FrameSeeds(0).mitsuba(len(counts)))
    return image.mean(axis=2), renderer.ground_truth()


def opencv_pixels(cam, points, skew_aware=False):
    """Where OpenCV projects ``points``; with skew, K applied by hand to
    OpenCV's distorted normalised coordinates (projectPoints ignores K[0, 1])."""
    rvec, _ = cv2.Rodrigues(cam.R)
    dist = np.asarray(cam.dist_opencv())
    if not skew_aware:
        return cv2.projectPoints(points, rvec, cam.t, cam.K, dist)[0][:, 0]
    nd = cv2.projectPoints(points, rvec, cam.t, np.eye(3), dist)[0][:, 0]
    K = cam.K
    return np.stack([K[0, 0] * nd[:, 0] + K[0, 1] * nd[:, 1] + K[0, 2], K[1, 1] * nd[:, 1] + K[1, 2]], axis=1)


def perspective_shift_px(cam, points):
    """Exact pinhole shift (px) of each sphere's image centre from its projected centre.

    The image of a sphere (centre direction c, unit; angular radius alpha) is
    the conic p^T A p = 0, A = c c^T - cos^2(alpha) I, p = (x, y, 1); its
    centre solves A[:2, :2] x = -A[:2, 2]. K is affine, so it maps the
    ellipse's centre (= its area centroid) to the image's.
    """
    out = []
    for X in points:
        Xc = cam.R @ X + cam.t
        d = np.linalg.norm(Xc)
        A = np.outer(Xc / d, Xc / d) - (1.0 - (RADIUS_M / d) ** 2) * np.eye(3)
        x = -np.linalg.solve(A[:2, :2], A[:2, 2])
        u = cam.K[0, 0] * x[0] + cam.K[0, 1] * x[1] + cam.K[0, 2]
        v = cam.K[1, 1] * x[1] + cam.K[1, 2]
        ref = cam.K @ (Xc / Xc[2])
        out.append(np.hypot(u - ref[0], v - ref[1]))
    return np.array(out)


def centroid_errors(luminance, gt, expected):
    """Radiance-weighted centroids near each expected pixel; errors (px) and ids under them."""
    errors, ids = [], []
    for u, v in expected:
        u0, v0 = int(round(u)), int(round(v))
        vv, uu = np.mgrid[v0 - WINDOW:v0 + WINDOW + 1, u0 - WINDOW:u0 + WINDOW + 1]
        w = luminance[vv, uu]
        cu, cv = (w * uu).sum() / w.sum(), (w * vv).sum() / w.sum()
        errors.append(np.hypot(cu - u, cv - v))
        ids.append(int(gt["id"][int(round(cv)), int(round(cu))]))
    return np.array(errors), ids


def check_view(renderer, cam, skew_aware=False):
    points = sphere_centres()
    expected = opencv_pixels(cam, points, skew_aware)
    # preconditions: windows inside the image and apart, spheres a few px wide
    assert np.all((expected >= WINDOW + 1) & (expected <= [WIDTH - WINDOW - 2, HEIGHT - WINDOW - 2]))
    gaps = np.linalg.norm(expected[:, None] - expected[None], axis=2) + np.eye(len(points)) * 1e9
    assert gaps.min() > 2 * WINDOW + 1
    depth = (points @ cam.R.T + cam.t)[:, 2]
    assert np.all(2 * RADIUS_M * cam.fy / depth > 3.0)
    assert perspective_shift_px(cam, points).max() < 0.015

    luminance, gt = render(renderer, cam)
    errors, ids = centroid_errors(luminance, gt, expected)
    print(f"centroid vs OpenCV: largest error {errors.max():.4f} px, mean {errors.mean():.4f} px (limit {CENTROID_TOL_PX} px)")
    assert errors.max() < CENTROID_TOL_PX, errors
    assert ids == list(range(1, len(points) + 1))
    # all the light is in the windows: no sphere is missing or misplaced
    total = sum(luminance[int(round(v)) - WINDOW:int(round(v)) + WINDOW + 1, int(round(u)) - WINDOW:int(round(u)) + WINDOW + 1].sum()
                for u, v in expected)
    assert total == pytest.approx(luminance.sum(), rel=1e-6)
    return errors


def test_centroids_match_opencv_pinhole(scene_file):
    """fx != fy, off-centre (cx, cy), pose as R, t and as position / look_at."""
    cams = [load(scene_file, **rt_pose()).camera, load(scene_file, **LOOK_AT_POSE).camera]
    renderer = engine(load(scene_file, **rt_pose()))
    for cam in cams:
        check_view(renderer, cam)


def test_centroids_match_with_skew(scene_file):
    cam = load(scene_file, skew=6.0, **LOOK_AT_POSE).camera
    renderer = engine(load(scene_file, skew=6.0, **LOOK_AT_POSE))
    check_view(renderer, cam, skew_aware=True)


def test_centroids_match_opencv_with_distortion(scene_file):
    """Brown-Conrady (k1, k2, p1, p2, k3 all nonzero), both poses."""
    renderer = engine(load(scene_file, distortion=DISTORTION, **rt_pose()))
    for pose in (rt_pose(), LOOK_AT_POSE):
        cam = load(scene_file, distortion=DISTORTION, **pose).camera
        # the distortion must move the spheres, or this would repeat the pinhole test
        shift = opencv_pixels(cam, sphere_centres()) - opencv_pixels(load(scene_file, **pose).camera, sphere_centres())
        assert np.abs(shift).max() > 4.0
        check_view(renderer, cam)
