"""Good configs: shipped ones validate, defaults and the derived camera (scene files: tests/scene/test_loader.py).

References: the intrinsics formulas of DESIGN.md written out here by hand
(fov -> fx = (W/2) / tan(fov/2); focal length -> f / pitch, or s_i / pitch
with s_i = f s_o / (s_o - f) for a focused thin lens), OpenCV's
``cv2.projectPoints`` for the pose, and the blur-circle definition
c = A s_i |1/z - 1/s_o| for the depth-of-field figures ``render check`` prints.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import cv2
import numpy as np
import pytest

from render.api import load_config
from render.camera.report import optics
from render.cli import main

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = sorted((ROOT / "configs").glob("*.toml"))

POSE = "position = [0.0, 0.0, 3.0]\nlook_at = [0.0, 0.0, 0.0]\n"
# tolerance for quantities computed by the same double-precision formula in two
# ways (order of operations only): a few ulps
REL = 1e-12


# ---------------------------------------------------------------- shipped configs


@pytest.mark.parametrize("path", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_shipped_configs_validate(path, capsys):
    loaded = load_config(path)
    assert Path(loaded.cfg.scene.file).is_file()
    assert main(["check", str(path)]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"{path}: ok")


# ---------------------------------------------------------------- defaults


def test_defaults(project):
    W, H = 64, 48
    loaded = load_config(project(f"width = {W}\nheight = {H}\nfx = 60.0\n{POSE}", name="my_cam.toml"))
    cam, cfg = loaded.camera, loaded.cfg
    assert loaded.name == "my_cam" and cfg.seed == 0
    assert cam.model == "pinhole"
    assert cam.fy == cam.fx == 60.0
    assert (cam.K[0, 2], cam.K[1, 2]) == ((W - 1) / 2, (H - 1) / 2)  # centre of the pixel grid, pixel centres at integers
    assert cam.K[0, 1] == 0.0 and list(cam.K[2]) == [0.0, 0.0, 1.0]
    assert cam.dist_opencv() == [0.0] * 5
    r = cfg.render
    assert (r.spp, r.max_depth, r.variant, r.threads) == (64, 8, "llvm_ad_rgb", 0)
    o = cfg.outputs
    assert (o.exr, o.png, o.raw, o.dng, o.metadata) == (True, True, True, False, True)
    assert cfg.sensor is None and cfg.dataset is None
    # default up is world +y: image up (-y_cam) points along it
    assert np.allclose(cam.R[1], [0.0, -1.0, 0.0])


def test_default_camera_size(project):
    cam = load_config(project(f"fx = 500.0\n{POSE}")).camera
    assert (cam.width, cam.height) == (640, 480)


def test_explicit_intrinsics_are_kept(project):
    cam = load_config(project(f"width = 64\nheight = 48\nfx = 61.5\nfy = 57.25\ncx = 30.1\ncy = 20.7\nskew = 0.3\n{POSE}")).camera
    assert np.array_equal(cam.K, [[61.5, 0.3, 30.1], [0.0, 57.25, 20.7], [0.0, 0.0, 1.0]])


# ---------------------------------------------------------------- the three intrinsics groups


@pytest.mark.parametrize("W, H, fov", [(64, 48, 60.0), (101, 33, 120.0), (640, 480, 5.0)])
def test_fov_group(project, W, H, fov):
    cam = load_config(project(f"width = {W}\nheight = {H}\nfov_deg = {fov}\n{POSE}")).camera
    fx = (W / 2) / math.tan(math.radians(fov) / 2)
    assert cam.fx == pytest.approx(fx, rel=REL) and cam.fy == pytest.approx(fx, rel=REL)
    assert (cam.K[0, 2], cam.K[1, 2]) == ((W - 1) / 2, (H - 1) / 2)


@pytest.mark.parametrize("f_mm, sensor_mm, W", [(50.0, 36.0, 640), (4.0, 5.6, 160), (100.0, 23.5, 64)])
def test_focal_length_group_pinhole(project, f_mm, sensor_mm, W):
    cam = load_config(project(f"width = {W}\nheight = 48\nfocal_length_mm = {f_mm}\nsensor_width_mm = {sensor_mm}\n{POSE}")).camera
    pitch_m = sensor_mm * 1e-3 / W
    assert cam.fx == pytest.approx(f_mm * 1e-3 / pitch_m, rel=REL) and cam.fy == cam.fx
    assert cam.pixel_pitch_m == pytest.approx(pitch_m, rel=REL)


def test_focal_length_group_with_sensor_pitch(project):
    """Without sensor_width_mm the pitch comes from [sensor] pixel_pitch_um."""
    cam = load_config(project(f"width = 64\nheight = 48\nfocal_length_mm = 8.0\n{POSE}\n[sensor]\npixel_pitch_um = 3.45\n")).camera
    assert cam.fx == pytest.approx(8e-3 / 3.45e-6, rel=REL)
    assert cam.pixel_pitch_m == pytest.approx(3.45e-6, rel=REL)


@pytest.mark.parametrize("f_mm, s_o, N", [(50.0, 2.5, 2.8), (35.0, 0.4, 1.4), (85.0, 10.0, 8.0)])
def test_focal_length_group_thin_lens(project, f_mm, s_o, N):
    """A focused thin lens images at s_i = f s_o / (s_o - f): fx = s_i / pitch, not f / pitch."""
    W = 640
    cfg = project(f'model = "thin_lens"\nwidth = {W}\nheight = 480\nsensor_width_mm = 36.0\n{POSE}'
                  f"\n[camera.lens]\nfocal_length_mm = {f_mm}\nf_number = {N}\nfocus_distance_m = {s_o}\n")
    cam = load_config(cfg).camera
    f, pitch = f_mm * 1e-3, 36e-3 / W
    s_i = f * s_o / (s_o - f)
    assert cam.fx == pytest.approx(s_i / pitch, rel=REL) and cam.fy == cam.fx
    assert cam.fx > f / pitch  # focused closer than infinity, the image is magnified
    assert cam.aperture_diameter_m == pytest.approx(f / N, rel=REL)


def test_orthographic_K(project):
    cam = load_config(project('model = "orthographic"\nwidth = 64\nheight = 48\nmetres_per_pixel = 0.02\n' + POSE)).camera
    assert np.allclose(cam.K, [[50.0, 0.0, 31.5], [0.0, 50.0, 23.5], [0.0, 0.0, 1.0]], rtol=REL)


# ---------------------------------------------------------------- extrinsics


LOOK_ATS = [
    ([0.0, 1.0, 4.0], [0.0, 1.0, 0.0], [0.0, 1.0, 0.0]),
    ([2.0, -1.0, 0.5], [-0.3, 0.4, 0.2], [0.0, 1.0, 0.0]),
    ([1.0, 2.0, 3.0], [3.0, -2.0, 1.0], [0.2, 0.1, 1.0]),
    ([0.0, 5.0, 0.01], [0.0, 0.0, 0.0], [0.0, 1.0, 0.0]),  # nearly looking straight down
]


@pytest.mark.parametrize("position, target, up", LOOK_ATS)
def test_look_at_pose(project, position, target, up):
    W, H, fx, fy, cx, cy = 160, 120, 150.0, 140.0, 77.3, 61.9
    cam = load_config(project(f"width = {W}\nheight = {H}\nfx = {fx}\nfy = {fy}\ncx = {cx}\ncy = {cy}\n"
                              f"position = {position}\nlook_at = {target}\nup = {up}\n")).camera
    R, t = cam.R, cam.t
    # tolerance: rounding of a few normalisations and cross products in double precision
    assert np.allclose(R @ R.T, np.eye(3), atol=1e-12) and np.linalg.det(R) == pytest.approx(1.0, abs=1e-12)
    assert np.allclose(cam.centre, position, atol=1e-12)
    d = R @ (np.asarray(target) - position)  # the view direction in camera axes: +z
    assert np.allclose(d / np.linalg.norm(d), [0.0, 0.0, 1.0], atol=1e-12)
    rvec, _ = cv2.Rodrigues(R)
    pts = np.array([target, np.asarray(target) + 0.1 * np.asarray(up) / np.linalg.norm(up)], float)
    uv, _ = cv2.projectPoints(pts, rvec, t, cam.K, np.zeros(5))
    uv = uv.reshape(-1, 2)
    # tolerance: OpenCV's Rodrigues round trip keeps ~1e-12 relative accuracy; 1e-8 px is far below anything visible
    assert np.allclose(uv[0], [cx, cy], atol=1e-8)
    assert uv[1, 1] < cy  # a point above the target appears above the image centre (v grows down)


def test_R_t_are_taken_as_given(project):
    a = math.radians(30.0)
    R = [[math.cos(a), 0.0, -math.sin(a)], [0.0, 1.0, 0.0], [math.sin(a), 0.0, math.cos(a)]]
    t = [0.1, -0.2, 3.0]
    cam = load_config(project(f"width = 64\nheight = 48\nfx = 60.0\nR = {R}\nt = {t}\n")).camera
    assert np.array_equal(cam.R, R) and np.array_equal(cam.t, t)
    rvec, _ = cv2.Rodrigues(np.asarray(R))
    C = cam.centre
    uv, _ = cv2.projectPoints(C[None] + 2.0 * np.asarray(R)[2][None], rvec, np.asarray(t), cam.K, np.zeros(5))
    assert np.allclose(uv.ravel(), [31.5, 23.5], atol=1e-9)  # a point on the optical axis lands on (cx, cy)


def test_distortion_in_opencv_order(project):
    cfg = project(f"width = 64\nheight = 48\nfx = 60.0\n{POSE}\n[camera.distortion]\nk1 = -0.1\nk2 = 0.02\np1 = 0.001\np2 = -0.002\nk3 = 0.003\n")
    assert load_config(cfg).camera.dist_opencv() == [-0.1, 0.02, 0.001, -0.002, 0.003]


# ---------------------------------------------------------------- render check


def _numbers(text: str, label: str) -> list[float]:
    line = next(l for l in text.splitlines() if l.startswith(label))
    return [float(x) for x in re.findall(r"-?\d+\.\d+(?:e[-+]?\d+)?|-?\d+(?=\s|$|,)", line[len(label):])]


def _blur_limits(f, N, s_o, c, s_i):
    """Depths where c = A s_i |1/z - 1/s_o| with A = f / N (DESIGN.md), solved for z."""
    k = c * N / (f * s_i)
    near = 1.0 / (1.0 / s_o + k)
    far = 1.0 / (1.0 / s_o - k) if 1.0 / s_o > k else math.inf
    return near, far


THIN_LENSES = [(50.0, 2.8, 2.5, 36.0, 640, 480), (35.0, 1.4, 0.5, 23.5, 320, 240), (8.0, 8.0, 1.5, 2.2, 64, 48)]


@pytest.mark.parametrize("f_mm, N, s_o, sensor_mm, W, H", THIN_LENSES)
def test_check_thin_lens_figures(project, capsys, f_mm, N, s_o, sensor_mm, W, H):
    cfg = project(f'model = "thin_lens"\nwidth = {W}\nheight = {H}\nsensor_width_mm = {sensor_mm}\n{POSE}'
                  f"\n[camera.lens]\nfocal_length_mm = {f_mm}\nf_number = {N}\nfocus_distance_m = {s_o}\n")
    f = f_mm * 1e-3
    pitch = sensor_mm * 1e-3 / W
    s_i = f * s_o / (s_o - f)
    fx = s_i / pitch
    c = s_i / fx  # circle of confusion: one pixel
    H_m = f * f / (N * c) + f
    near, far = _blur_limits(f, N, s_o, c, s_i)
    hfov = math.degrees(2 * math.atan(W / (2 * fx)))  # centred principal point: symmetric about the axis
    vfov = math.degrees(2 * math.atan(H / (2 * fx)))

    lens = optics(load_config(cfg).camera)["lens"]
    assert lens["aperture_diameter_mm"] == pytest.approx(f / N * 1e3, rel=REL)
    assert lens["image_distance_mm"] == pytest.approx(s_i * 1e3, rel=REL)
    assert lens["hyperfocal_m"] == pytest.approx(H_m, rel=REL)
    # tolerance: the textbook closed form and the solved blur-circle equation differ by rounding only
    assert lens["near_m"] == pytest.approx(near, rel=1e-10)
    assert lens["far_m"] == pytest.approx(far, rel=1e-10)

    assert main(["check", str(cfg)]) == 0
    out = capsys.readouterr().out
    # the printout has 4 decimals (3 for fov): compare to half a unit of the last digit
    assert _numbers(out, "K")[0] == pytest.approx(fx, abs=5e-5)
    assert _numbers(out, "K")[1] == pytest.approx(fx, abs=5e-5)
    assert _numbers(out, "K")[2:4] == pytest.approx([(W - 1) / 2, (H - 1) / 2], abs=5e-5)
    assert _numbers(out, "fov") == pytest.approx([hfov, vfov], abs=5e-4)
    assert _numbers(out, "aperture")[0] == pytest.approx(f / N * 1e3, abs=5e-5)
    assert _numbers(out, "image dist.")[0] == pytest.approx(s_i * 1e3, abs=5e-5)
    assert _numbers(out, "hyperfocal")[0] == pytest.approx(H_m, abs=5e-5)
    sharp = _numbers(out, "sharp from")
    assert sharp[0] == pytest.approx(near, abs=5e-5)
    if math.isinf(far):
        assert "infinity" in next(l for l in out.splitlines() if l.startswith("sharp from"))
    else:
        assert sharp[1] == pytest.approx(far, abs=5e-5)


def test_check_far_limit_is_infinite_beyond_the_hyperfocal_distance(project):
    """Focused beyond H, everything to infinity is sharp."""
    f, N, W = 8e-3, 8.0, 64
    pitch = 2.2e-3 / W
    H_m = f * f / (N * pitch) + f  # ~0.24 m with this tiny sensor's large pixels
    s_o = 2 * H_m
    cfg = project(f'model = "thin_lens"\nwidth = {W}\nheight = 48\nsensor_width_mm = 2.2\n{POSE}'
                  f"\n[camera.lens]\nfocal_length_mm = 8.0\nf_number = {N}\nfocus_distance_m = {s_o}\n")
    assert math.isinf(optics(load_config(cfg).camera)["lens"]["far_m"])


def test_check_fov_of_an_off_centre_pinhole(project, capsys):
    """Horizontal FOV across the pixel edges: atan((cx + 1/2)/fx) + atan((W - 1/2 - cx)/fx)."""
    W, H, fx, fy, cx, cy = 64, 48, 40.0, 50.0, 10.0, 30.0
    cfg = project(f"width = {W}\nheight = {H}\nfx = {fx}\nfy = {fy}\ncx = {cx}\ncy = {cy}\n{POSE}")
    assert main(["check", str(cfg)]) == 0
    out = capsys.readouterr().out
    h = math.degrees(math.atan((cx + 0.5) / fx) + math.atan((W - 0.5 - cx) / fx))
    v = math.degrees(math.atan((cy + 0.5) / fy) + math.atan((H - 0.5 - cy) / fy))
    assert _numbers(out, "fov") == pytest.approx([h, v], abs=5e-4)
    assert "aperture" not in out  # a pinhole has no lens figures


def test_check_fov_deg_round_trips(project, capsys):
    cfg = project(f"width = 64\nheight = 48\nfov_deg = 70.0\n{POSE}")
    assert main(["check", str(cfg)]) == 0
    assert _numbers(capsys.readouterr().out, "fov")[0] == pytest.approx(70.0, abs=5e-4)
