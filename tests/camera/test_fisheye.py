"""The fisheye model (plain numpy, no rendering) against ``cv2.fisheye`` and the Kannala-Brandt formula.

References: ``cv2.fisheye.projectPoints`` (OpenCV's own Kannala-Brandt, with
its skew ``alpha``), ``cv2.fisheye.undistortPoints`` (its inverse), and the
formula of DESIGN.md written out by hand below (:func:`kannala_brandt`).

OpenCV's fisheye functions take ``theta = atan(|(X/Z, Y/Z)|)``, not
``atan2(sqrt(X^2 + Y^2), Z)``: beyond 90 degrees (Z <= 0) they return the
image of the mirrored direction (:func:`test_opencv_cannot_see_beyond_90_degrees`).
There the reference is the hand-written formula, which equals OpenCV's to
1e-12 px wherever OpenCV is defined. ``cv2.fisheye.undistortPoints`` ignores
the skew (``alpha``) that ``projectPoints`` applies, so the inverse is
compared with it at zero skew.

Also here: the fisheye's config keys and their refusals, the JSON, ``render
check``, the natural vignetting law (docs/sensor.md) against the solid
angle each pixel sees, and the nerfstudio / COLMAP exports.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from render.api import load_config
from render.camera.arith import NUMPY
from render.camera.distortion import fisheye_fold_deg, fisheye_theta_d
from render.camera.projection import pixel_rays, project_camera, project_points
from render.cli import main
from render.dataset.exporters import colmap_text, transforms_json, write_exports
from render.sensor.photometry import fisheye_illumination, natural_vignetting
from tests.helpers import MINIMAL_CONFIG, config_problems

#: a 190-degree lens on a 200 x 200 image: r(95 deg) = 57.5 * 1.718 = 98.8 px
K190 = np.array([[57.5, 0.9, 99.3], [0.0, 56.8, 100.6], [0.0, 0.0, 1.0]])
D190 = np.array([0.021, -0.0042, 0.0006, -0.00004])
#: float64 evaluated in two orders: a few ulp of numbers of order 100 px
PIXEL_TOL = 1e-9

COEFFICIENT_SETS = {
    "equidistant": (0.0, 0.0, 0.0, 0.0),
    "mild": (0.021, -0.0042, 0.0006, -0.00004),
    "strong": (-0.08, 0.012, -0.004, 0.0007),
    "k4_only": (0.0, 0.0, 0.0, 0.003),
}


def kannala_brandt(Pc, K, D):
    """DESIGN.md's fisheye by hand: theta = atan2(sqrt(X^2+Y^2), Z), theta_d = theta (1 + k1 theta^2 + ...), then K with skew."""
    X, Y, Z = Pc[:, 0], Pc[:, 1], Pc[:, 2]
    r = np.sqrt(X * X + Y * Y)
    theta = np.arctan2(r, Z)
    k1, k2, k3, k4 = D
    theta_d = theta * (1 + k1 * theta**2 + k2 * theta**4 + k3 * theta**6 + k4 * theta**8)
    xd, yd = theta_d * X / r, theta_d * Y / r
    return np.stack([K[0, 0] * xd + K[0, 1] * yd + K[0, 2], K[1, 1] * yd + K[1, 2]], axis=1)


def directions(theta_deg, azimuth_deg):
    t, a = np.radians(theta_deg), np.radians(azimuth_deg)
    return np.stack([np.sin(t) * np.cos(a), np.sin(t) * np.sin(a), np.cos(t)], axis=-1)


def random_points(n, max_deg, seed=1):
    rng = np.random.default_rng(seed)
    d = directions(rng.uniform(0.5, max_deg, n), rng.uniform(-180, 180, n))
    return d * rng.uniform(0.3, 6.0, n)[:, None]


def opencv_fisheye(Pw, R, t, K, D):
    """cv2.fisheye.projectPoints with the skew as its alpha = K[0, 1] / fx (it ignores K[0, 1] itself)."""
    rvec, _ = cv2.Rodrigues(np.asarray(R, float))
    out, _ = cv2.fisheye.projectPoints(Pw.reshape(-1, 1, 3), rvec, np.asarray(t, float), K, np.asarray(D, float), alpha=K[0, 1] / K[0, 0])
    return out[:, 0]


# ------------------------------------------------------------------ projection
@pytest.mark.parametrize("name", sorted(COEFFICIENT_SETS))
def test_projection_equals_cv2_fisheye(name):
    D = np.array(COEFFICIENT_SETS[name])
    R, _ = cv2.Rodrigues(np.array([0.2, -0.35, 0.1]))
    t = np.array([0.3, -0.1, 0.5])
    Pc = random_points(3000, 89.5)
    Pw = (Pc - t) @ R  # R Pw + t = Pc
    ours = project_points(Pw, R, t, K190, D, model="fisheye")
    err = np.abs(ours - opencv_fisheye(Pw, R, t, K190, D)).max()
    print(f"{name}: largest difference from cv2.fisheye.projectPoints {err:.2e} px up to 89.5 deg (limit {PIXEL_TOL:g})")
    assert err < PIXEL_TOL
    # and the hand-written formula agrees with both
    assert np.abs(kannala_brandt(Pc, K190, D) - ours).max() < PIXEL_TOL


def test_opencv_cannot_see_beyond_90_degrees():
    """Why the reference beyond 90 degrees is the formula, not OpenCV: cv2.fisheye
    maps a direction at theta > 90 degrees where the formula puts 180 - theta, mirrored."""
    theta = np.array([91.0, 95.0, 120.0])
    Pc = directions(theta, 30.0)
    cv = opencv_fisheye(Pc, np.eye(3), np.zeros(3), K190, D190)
    mirrored = kannala_brandt(directions(180.0 - theta, 210.0), K190, D190)
    assert np.abs(cv - mirrored).max() < PIXEL_TOL
    ours = project_points(Pc, np.eye(3), np.zeros(3), K190, D190, model="fisheye")
    assert np.abs(ours - kannala_brandt(Pc, K190, D190)).max() < PIXEL_TOL
    assert np.hypot(*(ours - cv).T).min() > 10.0


def test_round_trip_up_to_95_degrees_and_beyond():
    """pixel -> ray -> pixel over every pixel of a 190-degree lens's circle (and to 100 deg), and ray -> pixel -> ray."""
    u, v = np.meshgrid(np.arange(-0.5, 200.0, 0.5), np.arange(-0.5, 200.0, 0.5))
    d = pixel_rays(u, v, K190, D190, model="fisheye")
    theta = np.degrees(np.arccos(np.clip(d[..., 2], -1, 1)))
    inside = theta <= 100.0
    assert theta[inside].max() > 99.0  # the grid reaches the edge of the test zone
    back = np.stack(project_camera(d[..., 0], d[..., 1], d[..., 2], "fisheye", K190, D190), axis=-1)
    err = np.hypot(*(back - np.stack([u, v], -1))[inside].T).max()
    print(f"pixel -> ray -> pixel up to 100 deg: largest error {err:.2e} px (limit {PIXEL_TOL:g})")
    assert err < PIXEL_TOL
    assert np.allclose(np.linalg.norm(d, axis=-1), 1.0, atol=1e-14)
    Pc = random_points(3000, 95.0, seed=4)
    px = project_points(Pc, np.eye(3), np.zeros(3), K190, D190, model="fisheye")
    rays = pixel_rays(px[:, 0], px[:, 1], K190, D190, model="fisheye")
    unit = Pc / np.linalg.norm(Pc, axis=1, keepdims=True)
    assert np.abs(rays - unit).max() < 1e-12


def test_the_shared_geometry_takes_its_functions_by_name():
    """The kernel passes Dr.Jit's functions as ``xp``; numpy's are the default (render.camera.arith)."""
    from render.camera.projection import camera_to_normalised, normalised_ray

    Pc = random_points(100, 120.0, seed=9)
    assert np.array_equal(camera_to_normalised(*Pc.T, "fisheye"), camera_to_normalised(*Pc.T, "fisheye", NUMPY))
    assert NUMPY.select(np.array([True, False]), 1.0, 2.0).tolist() == [1.0, 2.0]
    # on the axis the fisheye ray is +z exactly (no 0 / 0)
    _, d = normalised_ray(np.zeros(1), np.zeros(1), "fisheye")
    assert [float(c[0]) for c in d] == [0.0, 0.0, 1.0]


def test_inverse_equals_cv2_fisheye_undistortPoints():
    K = K190.copy()
    K[0, 1] = 0.0  # cv2.fisheye.undistortPoints ignores alpha
    u, v = np.meshgrid(np.linspace(20, 180, 33), np.linspace(20, 180, 33))
    d = pixel_rays(u, v, K, D190, model="fisheye")
    front = d[..., 2] > 0.1  # OpenCV returns X/Z, Y/Z: only in front of the camera
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-15)
    cv = cv2.fisheye.undistortPoints(np.stack([u[front], v[front]], -1).reshape(-1, 1, 2), K, D190, criteria=crit)[:, 0]
    err = np.abs(cv - d[front][:, :2] / d[front][:, 2:]).max()
    assert err < 1e-10, err


# ------------------------------------------------------------------ config
def fisheye_config(**camera):
    cfg = {"scene": MINIMAL_CONFIG["scene"],
           "camera": {"model": "fisheye", "width": 200, "height": 200, "fx": 57.5, "fy": 56.8, "cx": 99.3, "cy": 100.6, "skew": 0.9,
                      "position": [0.0, 0.0, 0.0], "look_at": [0.0, 0.0, 1.0], "image_circle_deg": 190.0,
                      "distortion": dict(zip(("k1", "k2", "k3", "k4"), D190.tolist()))}}
    cfg["camera"].update(camera)
    return cfg


def test_config_gives_the_cv2_fisheye_camera():
    cam = load_config(fisheye_config()).camera
    assert cam.model == "fisheye" and cam.image_circle_deg == 190.0
    assert np.array_equal(cam.K, K190) and np.array_equal(cam.dist, D190)
    js = cam.to_json()
    assert js["model"] == "fisheye" and js["dist"] == D190.tolist() and js["image_circle_deg"] == 190.0
    assert js["K"] == K190.tolist()
    # the camera's own projection is cv2.fisheye's with the JSON's K and dist
    Pw = random_points(50, 85.0) + [0.0, 0.0, 0.0]
    ref = opencv_fisheye(Pw, np.array(js["R"]), np.array(js["t"]), np.array(js["K"]), js["dist"])
    assert np.abs(cam.project(Pw) - ref).max() < PIXEL_TOL
    assert cam.image_circle_radius == pytest.approx(fisheye_theta_d(math.radians(95.0), D190), rel=1e-15)
    # the default image circle
    assert load_config(fisheye_config(image_circle_deg=None)).camera.image_circle_deg == 180.0


def test_field_of_view():
    # the 190-degree circle fits inside the 200 x 200 image: the field is the circle's
    h, v = load_config(fisheye_config()).camera.fov_deg()
    assert h == pytest.approx(190.0) and v == pytest.approx(190.0)
    # an equidistant lens on a narrower image: the angle at the edges, theta = r / f
    cam = load_config(fisheye_config(width=120, height=90, fx=50.0, fy=50.0, cx=59.5, cy=44.5, skew=0.0, distortion={})).camera
    h, v = cam.fov_deg()
    assert h == pytest.approx(math.degrees(120 / 50.0)) and v == pytest.approx(math.degrees(90 / 50.0))


def test_focal_length_and_sensor():
    """focal_length_mm + sensor_width_mm: fx = f / pitch, so an equidistant image radius is f theta on the sensor."""
    cam = load_config(fisheye_config(fx=None, fy=None, cx=None, cy=None, skew=0.0, focal_length_mm=1.8, sensor_width_mm=4.0)).camera
    assert cam.fx == cam.fy == pytest.approx(1.8 / (4.0 / 200))
    assert cam.intrinsics == "focal_length_mm"


@pytest.mark.parametrize("key", ["p1", "p2", "k5", "k6"])
def test_brown_conrady_terms_are_refused(key):
    cfg = fisheye_config()
    cfg["camera"]["distortion"][key] = 0.001
    assert config_problems({}, cfg) == [(f"camera.distortion.{key}", "the fisheye model (cv2.fisheye, Kannala-Brandt) has only k1, k2, k3, k4")]


def test_theta_d_must_grow_inside_the_image_circle_only():
    """k1 = -0.12: d theta_d / d theta = 1 - 0.36 theta^2 is 0 at theta = 1 / 0.6 rad = 95.5 deg."""
    fold = math.degrees(1.0 / math.sqrt(0.36))
    assert fisheye_fold_deg((-0.12, 0, 0, 0), math.radians(100.0)) == pytest.approx(fold, rel=1e-9)
    problems = config_problems({}, fisheye_config(image_circle_deg=192.0, distortion={"k1": -0.12}))
    assert len(problems) == 1 and problems[0][0] == "camera.distortion" and "not monotonic inside the image circle" in problems[0][1]
    assert f"{fold:.4g} deg" in problems[0][1]
    # the same lens with a 190-degree circle folds only outside it (and outside the image): accepted
    assert config_problems({}, fisheye_config(image_circle_deg=190.0, distortion={"k1": -0.12})) == []
    # a fold caught only by the grid: a double root of the slope (1 - 0.5 s)^2 at s = 2
    k = (-1.0 / 3.0, 0.05, 0.0, 0.0)
    assert fisheye_fold_deg(k, 2.0) == pytest.approx(math.degrees(math.sqrt(2.0)), abs=0.05)


@pytest.mark.parametrize(("values", "key"), [
    ({"camera.fov_deg": 120.0, "camera.fx": None, "camera.fy": None}, "camera.fov_deg"),
    ({"camera.image_circle_deg": 0.0}, "camera.image_circle_deg"),
    ({"camera.image_circle_deg": 361.0}, "camera.image_circle_deg"),
    ({"camera.lens": {"f_number": 2.0, "focus_distance_m": 1.0}}, "camera.lens"),
])
def test_other_fisheye_refusals(values, key):
    problems = config_problems(values, fisheye_config())
    assert [k for k, _ in problems] == [key], problems


def test_image_circle_only_for_the_fisheye():
    assert config_problems({"camera.image_circle_deg": 120.0}) == [("camera.image_circle_deg", "only for the fisheye model (model is 'pinhole')")]


def test_render_check_reports_the_fisheye(tmp_path, capsys):
    import tomli_w

    path = tmp_path / "fisheye.toml"
    path.write_text(tomli_w.dumps(fisheye_config()))
    assert main(["check", str(path)]) == 0
    out = capsys.readouterr().out
    assert "camera       fisheye, 200 x 200 px" in out
    assert "cv2.fisheye alpha 0.01565" in out
    assert "image circle 190 deg" in out and "(cv2.fisheye k1 k2 k3 k4)" in out


# ------------------------------------------------------------------ natural vignetting
def pixel_solid_angles(cam):
    """Solid angle each pixel sees, from the rays through its 4 corners (two spherical triangles each)."""
    W, H = cam.width, cam.height
    u, v = np.meshgrid(np.arange(W + 1) - 0.5, np.arange(H + 1) - 0.5)
    c = pixel_rays(u, v, cam.K, cam.dist, model="fisheye")

    def triangle(a, b, d):  # Van Oosterom & Strackee
        num = np.abs(np.einsum("...i,...i", a, np.cross(b, d)))
        den = 1 + np.einsum("...i,...i", a, b) + np.einsum("...i,...i", b, d) + np.einsum("...i,...i", d, a)
        return 2 * np.arctan2(num, den)

    p00, p10, p01, p11 = c[:-1, :-1], c[:-1, 1:], c[1:, :-1], c[1:, 1:]
    return triangle(p00, p10, p11) + triangle(p00, p11, p01)


def test_fisheye_natural_vignetting_is_the_solid_angle_per_pixel():
    """With the entrance pupil facing every field direction (docs/sensor.md) a pixel's
    flux is L x pupil area x the solid angle it sees: relative illumination
    = that solid angle over the one on the axis. Measured independently of
    the law's formula, from the ray geometry alone."""
    cam = load_config(fisheye_config(skew=0.0)).camera
    ri = natural_vignetting(cam)
    omega = pixel_solid_angles(cam)
    centre = np.unravel_index(np.argmin(np.hypot(*np.meshgrid(np.arange(200) - cam.K[0, 2], np.arange(200) - cam.K[1, 2]))), ri.shape)
    rel = omega / omega[centre]
    d = pixel_rays(*np.meshgrid(np.arange(200.0), np.arange(200.0)), cam.K, cam.dist, model="fisheye")
    theta = np.degrees(np.arccos(d[..., 2]))
    zone = theta < 94.0  # pixels whose corners are all inside the circle
    err = np.abs(ri[zone] - rel[zone]).max()
    print(f"fisheye natural vignetting against the solid angle per pixel: largest difference {err:.2e} (limit 2e-4)")
    assert err < 2e-4  # float32 result; a pixel's solid angle is the law at its centre to O(pixel^2): ~2e-5 here
    assert np.all(ri[theta > 95.5] == 0.0)  # outside the image circle: black
    # the sensor stage takes this law when sensor.vignetting.natural (not cos^4 of K^-1)
    from render.sensor.photometry import cos4, relative_illumination

    loaded = load_config(fisheye_config(skew=0.0), {"sensor.pixel_pitch_um": 3.0})
    assert np.array_equal(relative_illumination(loaded.camera, loaded.cfg.sensor.vignetting), ri)
    assert np.abs(cos4(cam) - ri).max() > 0.5


def test_equidistant_and_equisolid_laws():
    cam = load_config(fisheye_config(skew=0.0, distortion={})).camera
    ri = fisheye_illumination(cam)
    d = pixel_rays(*np.meshgrid(np.arange(200.0), np.arange(200.0)), cam.K, cam.dist, model="fisheye")
    theta = np.arccos(d[..., 2])
    inside = theta < math.radians(95.0)
    assert np.abs(ri[inside] - (np.sin(theta) / np.maximum(theta, 1e-12))[inside]).max() < 1e-6
    # 2 sin(theta / 2) as a Kannala-Brandt series: uniform illumination (an equal-area lens)
    equisolid = {"k1": -1 / 24, "k2": 1 / 1920, "k3": -1 / 322560, "k4": 1 / 92897280}
    ri = fisheye_illumination(load_config(fisheye_config(skew=0.0, distortion=equisolid)).camera)
    lit = ri > 0
    assert np.abs(ri[lit] - 1.0).max() < 1e-5


# ------------------------------------------------------------------ exports
def records(cam_json, n=2):
    return [{"frame_index": i, "camera": cam_json, "files": {"png": {"path": f"frames/{i:06d}.png"}}} for i in range(n)]


def test_nerfstudio_and_colmap_get_opencv_fisheye(tmp_path):
    js = load_config(fisheye_config(skew=0.0)).camera.to_json()
    ns = transforms_json(records(js))
    assert ns["camera_model"] == "OPENCV_FISHEYE"
    assert (ns["fl_x"], ns["fl_y"], ns["cx"], ns["cy"]) == (57.5, 56.8, 99.8, 101.1)
    assert [ns[k] for k in ("k1", "k2", "k3", "k4")] == D190.tolist()
    assert not {"p1", "p2"} & set(ns)
    line = colmap_text(records(js))["cameras.txt"].splitlines()[-1].split()
    assert line[1:4] == ["OPENCV_FISHEYE", "200", "200"]
    assert [float(p) for p in line[4:]] == [57.5, 56.8, 99.8, 101.1, *D190.tolist()]
    assert write_exports(tmp_path, records(js)) == []
    assert (tmp_path / "colmap" / "cameras.txt").is_file() and (tmp_path / "transforms.json").is_file()
    # OpenCV's alpha has no place in either format: not written, with a note
    skewed = load_config(fisheye_config()).camera.to_json()
    assert write_exports(tmp_path / "skew", records(skewed)) and not (tmp_path / "skew" / "transforms.json").exists()
