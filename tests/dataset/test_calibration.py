"""The shipped calibration dataset recovers its own camera through OpenCV.

``configs/dataset_calibration.toml`` renders 20 views of the checkerboard
target (moved, turned and rolled in front of a camera with fx != fy, an
off-centre principal point and Brown-Conrady distortion, the camera itself
orbiting a little). ``cv2.findChessboardCorners`` + ``cv2.cornerSubPix`` on
each frame's linear radiance (EXR) and ``cv2.calibrateCameraExtended``
(starting from nothing) must recover the K and dist stored in the frames'
JSON with the core pipeline's tolerances (issue 2): fx, fy within 0.3 %,
cx, cy within 1.5 px, RMS < 0.15 px, each distortion coefficient within 3
of the calibration's own standard deviations and determined to better than
a third of its size.

Measured here: RMS 0.070 px, fx 0.05 % and fy 0.03 % off, cx 0.18 px and
cy 0.06 px off, k1, k2, p1, p2 within 0.4 of their standard deviations.
"""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from render.dataset.run import run_dataset
from tests.helpers import ROOT, read_exr

CONFIG = ROOT / "configs" / "dataset_calibration.toml"


@pytest.fixture(scope="module")
def calibration(tmp_path_factory):
    out = tmp_path_factory.mktemp("calibration") / "out"
    summary = run_dataset(CONFIG, out, quiet=True)
    assert not summary.failed
    frames = [json.loads((out / "frames" / f"{i:06d}.json").read_text()) for i in range(summary.frames)]
    found = []
    for i in range(summary.frames):
        exr = read_exr(out / "frames" / f"{i:06d}.exr")
        grey = ((exr["R"] + exr["G"] + exr["B"]) / 3.0).astype(np.float32)
        # the background is radiance 1, the board's white squares 0.85
        ok, corners = cv2.findChessboardCorners(np.clip(grey * 240.0, 0, 255).astype(np.uint8), (9, 6),
                                                flags=cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE)
        if ok:
            crit = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 100, 1e-4)
            found.append(cv2.cornerSubPix(grey, corners, (5, 5), (-1, -1), crit))
    return frames, found


def test_views_differ_and_share_one_camera(calibration):
    frames, found = calibration
    assert len(found) >= 15  # almost every view shows the whole board
    cams = [f["camera"] for f in frames]
    assert all(c["K"] == cams[0]["K"] and c["dist"] == cams[0]["dist"] for c in cams)
    rotations = np.array([f["dataset"]["sampled"]["scene.objects.board.rotation_deg"] for f in frames])
    assert np.abs(rotations[:, :2]).max(axis=1).mean() > 15.0  # tilted views constrain the focal lengths


def test_calibrate_camera_recovers_k_and_distortion(calibration):
    frames, found = calibration
    cam = frames[0]["camera"]
    K0, d0 = np.asarray(cam["K"]), cam["dist"]
    i, j = np.meshgrid(np.arange(9), np.arange(6))
    grid = np.stack([i.ravel() * 0.04, j.ravel() * 0.04, np.zeros(i.size)], axis=1).astype(np.float32)
    # k3 held at its true value 0: the corners' normalised radius stays below ~0.5,
    # where k3 r^6 trades off against k2 (as in the core pipeline's test)
    rms, K, dist, _, _, sd, _, _ = cv2.calibrateCameraExtended(
        [grid] * len(found), found, (cam["width"], cam["height"]), None, None, flags=cv2.CALIB_FIX_K3)
    dist, sd = dist.ravel(), sd.ravel()
    print(f"dataset calibration: rms {rms:.4f} px (limit 0.15); fx {K[0, 0]:.3f} (true {K0[0, 0]:.3f}), fy {K[1, 1]:.3f} "
          f"(true {K0[1, 1]:.3f}; rel. limit 3e-3); cx {K[0, 2]:.3f} (true {K0[0, 2]:.3f}), cy {K[1, 2]:.3f} (true {K0[1, 2]:.3f}; "
          f"limit 1.5 px); k1..p2 {dist[:4]} (true {d0[:4]}, limit 3 sd = {3 * sd[4:8]})")
    assert rms < 0.15  # acceptance criteria (issue 2): RMS, fx and fy within 0.3 %, cx and cy within 1.5 px
    assert K[0, 0] == pytest.approx(K0[0, 0], rel=3e-3) and K[1, 1] == pytest.approx(K0[1, 1], rel=3e-3)
    assert abs(K[0, 2] - K0[0, 2]) < 1.5 and abs(K[1, 2] - K0[1, 2]) < 1.5
    for n, name in enumerate(("k1", "k2", "p1", "p2")):  # sd order: fx, fy, cx, cy, k1, k2, p1, p2, k3
        assert abs(dist[n] - d0[n]) < 3.0 * sd[4 + n], (name, dist[n], d0[n], sd[4 + n])
        assert 3.0 * sd[4 + n] < abs(d0[n]), (name, sd[4 + n])
