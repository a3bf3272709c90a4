"""Multi-camera rigs against OpenCV: stereoCalibrate, stereoRectify + StereoSGBM, exact disparity.

* ``cv2.stereoCalibrate`` (intrinsics fixed to the JSON's K) on 10 rendered
  chessboard views of a two-camera rig recovers the rig's relative rotation
  within 0.05 degrees and its translation within 0.2 % (the issue's limits;
  corner detection at 320 x 240 is good to ~0.05 px, which moves R by
  ~0.005 degrees and T by ~0.05 % over 10 views).
* A rectified pinhole pair on a textured scene: ``cv2.StereoSGBM`` disparity
  turned into depth ``fx B / d`` has a median error below 1 % against the
  ground-truth Z; the ground-truth disparity channel is exactly ``fx B / Z``.
* Bad rig tables exit 2 naming the key, writing nothing.
"""

from __future__ import annotations

import json
import math

import cv2
import numpy as np
import pytest

from render.api import load_config, render_rig, write_rig
from render.cli import main
from render.errors import ConfigError
from render.frame import FramePipeline
from render.rig import relative_pose
from tests.helpers import ROOT, read_exr, write

YAW_DEG = -4.0  # the right camera turned inwards (towards the left one): a rotation for stereoCalibrate to find
BASELINE_M = 0.12
#: the textured pair's baseline: disparities of 25-40 px, where SGBM's ~0.1 px matching error is < 0.5 % of depth
STEREO_B = 0.3


def yaw(deg):
    a = math.radians(deg)
    return [[math.cos(a), 0.0, -math.sin(a)], [0.0, 1.0, 0.0], [math.sin(a), 0.0, math.cos(a)]]


def rig_config(position, look_at, right_R=None, width=320, height=240, spp=8, **outputs):
    camera = {"width": width, "height": height, "fov_deg": 50.0}
    right = {"name": "right", **camera, "t_rig": [-BASELINE_M, 0.0, 0.0]}
    if right_R is not None:
        right["R_rig"] = right_R
    return {
        "name": "rig",
        "scene": {"file": str(ROOT / "scenes" / "checkerboard.toml")},
        "rig": {"position": position, "look_at": look_at, "cameras": [{"name": "left", **camera, "t_rig": [0.0, 0.0, 0.0]}, right]},
        "render": {"spp": spp, "max_depth": 2, "threads": 2},
        "outputs": outputs,
    }


def test_rig_json_relative_pose_is_opencvs_convention(tmp_path):
    loaded = load_config(rig_config([0.3, 0.1, 1.2], [0.0, 0.0, 0.0], right_R=yaw(YAW_DEG), width=32, height=24, spp=1))
    left, right = (c.loaded.camera for c in loaded.rig)
    R, T = relative_pose(*loaded.rig)
    # X_right = R X_left + T for any world point, from each camera's own world -> camera pose
    X = np.random.default_rng(0).normal(size=(10, 3))
    Xl = X @ left.R.T + left.t
    Xr = X @ right.R.T + right.t
    np.testing.assert_allclose(Xl @ R.T + T, Xr, atol=1e-12)
    files = write_rig(render_rig(loaded), loaded, tmp_path / "out")
    meta = json.loads(files["rig.json"].read_text())
    np.testing.assert_allclose(meta["relative"]["right"]["R"], R, atol=1e-15)
    assert set(meta["cameras"]) == {"left", "right"} and {"R1", "R2", "P1", "P2", "Q"} <= set(meta["stereo_rectify"])
    # each camera's own JSON holds its pose: t_rig is in the camera's frame (OpenCV's T), so the right
    # camera's centre is the left one's plus R_body^T R_rig^T (B, 0, 0): 12 cm along its own x axis
    right_json = json.loads((tmp_path / "out" / "right" / "rig.json").read_text())
    R_rig = np.array(yaw(YAW_DEG))
    np.testing.assert_allclose(-np.array(right_json["camera"]["R"]).T @ right_json["camera"]["t"],
                               -left.R.T @ left.t + left.R.T @ R_rig.T @ [BASELINE_M, 0.0, 0.0], atol=1e-12)


def detect(grey, pattern):
    found, corners = cv2.findChessboardCornersSB(grey, pattern, flags=cv2.CALIB_CB_ACCURACY)
    return corners.reshape(-1, 2) if found else None


def matched(detected, labels):
    """The detected corners in the order of our labels (association only: the nearest label)."""
    d = np.linalg.norm(detected[:, None, :] - labels[None, :, :], axis=2)
    order = d.argmin(axis=0)
    assert len(set(order)) == len(labels) and d.min(axis=0).max() < 2.0
    return detected[order]


def test_stereo_calibrate_recovers_the_rig(tmp_path):
    base = rig_config([0.0, 0.0, 1.0], [0.0, 0.0, 0.0], right_R=yaw(YAW_DEG))
    first = load_config(base)
    pipelines = [FramePipeline(c.loaded) for c in first.rig]
    board = first.scene.object("board")
    cols, rows = board.inner_corners
    objp = np.array([[(i - (cols - 1) / 2) * board.square_m, ((rows - 1) / 2 - j) * board.square_m, 0.0]
                     for j in range(rows) for i in range(cols)], np.float32)
    world = board.chessboard_corners()
    views = {"left": [], "right": []}
    rng = np.random.default_rng(4)
    for k in range(10):
        az, el = rng.uniform(-25, 25), rng.uniform(-20, 20)
        r = rng.uniform(0.85, 1.05)
        pos = [r * math.sin(math.radians(az)) * math.cos(math.radians(el)) + 0.06, r * math.sin(math.radians(el)),
               r * math.cos(math.radians(az)) * math.cos(math.radians(el))]
        cfg = dict(base, rig=dict(base["rig"], position=pos, look_at=[rng.uniform(-0.05, 0.05), rng.uniform(-0.05, 0.05), 0.0]))
        loaded = load_config(cfg)
        for i, (cam, pipeline) in enumerate(zip(loaded.rig, pipelines)):
            frame = pipeline.frame(cam.loaded, k, camera_index=i)
            grey = cv2.cvtColor(frame.image, cv2.COLOR_RGB2GRAY)
            corners = detect(grey, (cols, rows))
            assert corners is not None, (k, cam.name)
            views[cam.name].append(matched(corners, cam.loaded.camera.project(world)).astype(np.float32))
    K = [c.loaded.camera.K for c in first.rig]
    size = (first.rig[0].loaded.camera.width, first.rig[0].loaded.camera.height)
    rms, *_, R, T, _, _ = cv2.stereoCalibrate([objp] * 10, views["left"], views["right"], K[0], np.zeros(5), K[1], np.zeros(5),
                                              size, flags=cv2.CALIB_FIX_INTRINSIC)
    R_true, T_true = relative_pose(*first.rig)
    angle = math.degrees(np.linalg.norm(cv2.Rodrigues(R @ R_true.T)[0]))
    t_err = np.linalg.norm(T.ravel() - T_true) / np.linalg.norm(T_true)
    print(f"stereoCalibrate over 10 views: RMS {rms:.3f} px, R off by {angle:.4f} deg (limit 0.05), T off by {t_err:.3%} (limit 0.2 %)")
    assert angle < 0.05 and t_err < 0.002


TEXTURED = """
[[objects]]
name = "wall"
shape = "rectangle"
size = [6.0, 4.0]
position = [0.0, 0.0, -3.0]
material = {{ type = "diffuse", color = {{ type = "image", file = "{noise}" }} }}

[[objects]]
name = "ball"
shape = "sphere"
radius = 0.5
position = [0.3, 0.0, -2.0]
material = {{ type = "diffuse", color = {{ type = "image", file = "{noise}" }} }}

[[lights]]
type = "constant"
radiance = [1.0, 1.0, 1.0]
"""


@pytest.fixture(scope="module")
def stereo(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("stereo")
    from PIL import Image

    rng = np.random.default_rng(1)
    noise = rng.uniform(0.05, 0.95, (256, 256))
    noise = cv2.resize(cv2.resize(noise, (64, 64), interpolation=cv2.INTER_AREA), (512, 512), interpolation=cv2.INTER_CUBIC)
    Image.fromarray((np.clip(noise, 0, 1) * 255).astype(np.uint8)).convert("RGB").save(tmp / "noise.png")
    write(tmp / "textured.toml", TEXTURED.format(noise=tmp / "noise.png"))
    cfg = {
        "name": "pair",
        "scene": {"file": str(tmp / "textured.toml")},
        "rig": {"position": [0.0, 0.0, 0.0], "look_at": [0.0, 0.0, -1.0], "cameras": [
            {"name": "left", "width": 320, "height": 240, "fov_deg": 60.0, "t_rig": [0.0, 0.0, 0.0]},
            {"name": "right", "width": 320, "height": 240, "fov_deg": 60.0, "t_rig": [-STEREO_B, 0.0, 0.0]}]},
        "render": {"spp": 16, "max_depth": 2, "threads": 2},
        "outputs": {"disparity": True},
    }
    loaded = load_config(cfg)
    files = write_rig(render_rig(loaded), loaded, tmp / "out")
    return loaded, files


def test_ground_truth_disparity_is_fx_b_over_z(stereo):
    loaded, files = stereo
    fx = loaded.rig[0].loaded.camera.fx
    for name in ("left", "right"):
        exr = read_exr(files[name]["exr"])
        z = exr["Z"]
        expected = np.where(np.isfinite(z), np.float32(fx * STEREO_B) / z, 0.0).astype(np.float32)
        np.testing.assert_array_equal(exr["disparity"], expected)
        assert 20.0 < exr["disparity"].max() < 64.0


def test_sgbm_depth_on_the_rectified_pair(stereo):
    loaded, files = stereo
    left, right = (cv2.imread(str(files[n]["png"]), cv2.IMREAD_GRAYSCALE) for n in ("left", "right"))
    sgbm = cv2.StereoSGBM_create(minDisparity=0, numDisparities=64, blockSize=5, P1=8 * 25, P2=32 * 25,
                                 uniquenessRatio=10, speckleWindowSize=50, speckleRange=2, mode=cv2.STEREO_SGBM_MODE_HH)
    d = sgbm.compute(left, right).astype(np.float64) / 16.0  # StereoSGBM returns fixed point, 4 fraction bits
    z_true = read_exr(files["left"]["exr"])["Z"]
    fx = loaded.rig[0].loaded.camera.fx
    valid = (d > 1.0) & np.isfinite(z_true)
    valid[:, :64] = False  # no match for the left image's first numDisparities columns
    z = fx * STEREO_B / d[valid]
    err = np.abs(z / z_true[valid] - 1.0)
    print(f"StereoSGBM on the rectified pair: median depth error {np.median(err):.3%} over {valid.sum()} px (limit 1 %)")
    assert valid.sum() > 0.5 * valid.size and np.median(err) < 0.01


@pytest.mark.parametrize("edit, key", [
    (lambda c: c["rig"]["cameras"][1].pop("t_rig"), "rig.cameras[1].t_rig"),
    (lambda c: c["rig"]["cameras"][1].update(name="left"), "rig.cameras[1].name"),
    (lambda c: c.update(camera={"width": 32}), "rig"),
    (lambda c: c["rig"]["cameras"][0].update(position=[0.0, 0.0, 1.0]), "rig.cameras[0].position"),
    (lambda c: c["rig"]["cameras"][1].update(fx=-3.0), "rig.cameras[1].fx"),
    (lambda c: c["rig"]["cameras"][1].update(R_rig=yaw(3.0)) or c.update(outputs={"disparity": True}), "outputs.disparity"),
    (lambda c: c["rig"].update(cameras=c["rig"]["cameras"][:1]), "rig.cameras"),
])
def test_bad_rigs_exit_2_naming_the_key(tmp_path, capsys, edit, key):
    cfg = rig_config([0.0, 0.0, 1.0], [0.0, 0.0, 0.0], width=32, height=24, spp=1)
    edit(cfg)
    with pytest.raises(ConfigError) as e:
        load_config(cfg)
    assert any(line.startswith(f"<dict>: {key}:") or line.startswith(f"<dict>: {key}[") for line in e.value.lines), e.value.lines


def test_a_rig_camera_without_a_place_exits_2_from_the_command_line(tmp_path, capsys):
    cfg = write(tmp_path / "bad_rig.toml", f"""
        [scene]
        file = "{ROOT / 'scenes' / 'checkerboard.toml'}"
        [rig]
        position = [0.0, 0.0, 1.0]
        look_at = [0.0, 0.0, 0.0]
        [[rig.cameras]]
        name = "left"
        fov_deg = 50.0
        t_rig = [0.0, 0.0, 0.0]
        [[rig.cameras]]
        name = "right"
        fov_deg = 50.0
        """)
    assert main(["image", str(cfg), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"{cfg}: rig.cameras[1].t_rig: required: every rig camera's place on the rig body (R_rig defaults to identity)"]
    assert not (tmp_path / "out").exists()
