"""Calibration round trip: OpenCV calibrates the camera from our renders.

The shipped ``scenes/checkerboard.toml`` target (9 x 6 inner corners, 40 mm
squares) is rendered at 640 x 480 from 12 poses (the board tilted 30-38
degrees, rolled up to 35 degrees, pushed towards the sides of the view) by a
camera with fx != fy, an off-centre principal point and Brown-Conrady
distortion (k1, k2, p1, p2 nonzero). ``cv2.findChessboardCorners`` +
``cv2.cornerSubPix`` find the corners and ``cv2.calibrateCameraExtended``
recovers the camera, starting from nothing (no intrinsic guess).

Measured here (16 spp): detected corners within 0.18 px of where OpenCV
projects the board's corners (RMS 0.07 px, mean offset per view at most
0.015 px: no texture misalignment); calibration RMS 0.069 px, fx 0.028 %
and fy 0.025 % off, cx 0.13 px and cy 0.04 px off, k1, k2, p1, p2 within 0.9
of their standard deviations of the truth.
"""

from __future__ import annotations

import copy
import math

import cv2
import numpy as np
import pytest

from render.config import validate_frame
from render.seeds import FrameSeeds
from tests.helpers import ROOT, engine

WIDTH, HEIGHT = 640, 480
INTRINSICS = {"fx": 620.0, "fy": 600.0, "cx": 331.5, "cy": 228.0}
DISTORTION = {"k1": -0.18, "k2": 0.06, "p1": 0.0012, "p2": -0.0009}
#: 16 spp with the stratified sampler: the board's edges are anti-aliased
#: and the corner positions' noise (~0.07 px RMS) is well inside the budget
SPP = 16
#: (azimuth deg, elevation deg, distance m, look_at x, y m, roll deg): the
#: camera on a sphere around the board's centre (the board faces +z), the
#: board's inner squares kept 8 px inside the image
POSES = [
    (-35, 12, 0.62, 0.10, -0.08, 0), (35, -12, 0.54, 0.0, 0.04, 5), (30, 22, 0.52, 0.02, 0.0, -5),
    (-32, -22, 0.48, 0.0, 0.0, 10), (0, 38, 0.54, 0.0, 0.0, 0), (0, -38, 0.60, 0.0, 0.0, 15),
    (38, 0, 0.60, 0.0, 0.0, -15), (-38, 0, 0.56, 0.0, 0.0, 0), (22, 22, 0.64, 0.08, 0.0, 25),
    (-22, 22, 0.66, -0.06, 0.0, -25), (-25, -18, 0.60, 0.0, -0.04, 35), (25, -20, 0.60, 0.0, -0.02, -30),
]
#: detected corners against the true projection: cornerSubPix on
#: anti-aliased, noisy, perspective-distorted squares is good to ~0.1 px
CORNER_MAX_PX = 0.3
#: any texture misalignment shifts all corners of a view alike; noise averages
#: out over 54 corners to ~0.07 / sqrt(54) = 0.01 px
CORNER_MEAN_PX = 0.04


def camera_keys(az_deg, el_deg, distance_m, lx, ly, roll_deg) -> dict:
    az, el, roll = (math.radians(a) for a in (az_deg, el_deg, roll_deg))
    position = distance_m * np.array([math.sin(az) * math.cos(el), math.sin(el), math.cos(az) * math.cos(el)])
    return {"position": position.tolist(), "look_at": [lx, ly, 0.0], "up": [math.sin(roll), math.cos(roll), 0.0]}


def load(pose, tmp_path):
    raw = {"scene": {"file": str(ROOT / "scenes" / "checkerboard.toml")},
           "camera": {"width": WIDTH, "height": HEIGHT, **INTRINSICS, "distortion": dict(DISTORTION), **camera_keys(*pose)},
           # max_depth 2: the board lit directly by the constant environment
           "render": {"spp": SPP, "max_depth": 2}}
    return validate_frame(tmp_path / "calibration.toml", copy.deepcopy(raw))


@pytest.fixture(scope="module")
def views(tmp_path_factory):
    """Render every pose with one Renderer (one kernel) and detect the corners.

    Returns
    -------
    board : render.scene.description.Object
    found : list of (CameraModel, (54, 2) ndarray or None)
        The true camera and the detected corners of each view.
    """
    tmp = tmp_path_factory.mktemp("calibration")
    first = load(POSES[0], tmp)
    board = first.scene.object("board")
    renderer = engine(first)
    found = []
    for i, pose in enumerate(POSES):
        cam = load(pose, tmp).camera
        renderer.set_camera(cam)
        counts = renderer.pass_counts(SPP)
        grey = renderer.radiance(counts, FrameSeeds(0, i).mitsuba(len(counts))).mean(axis=2)
        # the background is radiance 1, the board's white squares 0.85
        grey8 = np.clip(grey * 240.0, 0, 255).astype(np.uint8)
        ok, corners = cv2.findChessboardCorners(grey8, tuple(board.inner_corners),
                                                flags=cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE)
        if ok:
            crit = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 100, 1e-4)
            corners = cv2.cornerSubPix(grey.astype(np.float32), corners, (5, 5), (-1, -1), crit).reshape(-1, 2)
        found.append((cam, corners if ok else None))
    return board, found


def true_corners_px(board, cam):
    rvec, _ = cv2.Rodrigues(cam.R)
    return cv2.projectPoints(board.chessboard_corners(), rvec, cam.t, cam.K, np.asarray(cam.dist_opencv()))[0][:, 0]


def test_poses_tilt_the_board_and_keep_it_in_view(views):
    board, found = views
    for cam, _ in found:
        # angle between the board's normal (+z) and the direction to the camera
        to_cam = cam.centre / np.linalg.norm(cam.centre)
        assert 30.0 < math.degrees(math.acos(to_cam[2])) < 40.0
        # the outer squares (one square beyond the inner corners, 25-50 px
        # wide here) stay inside the image
        px = true_corners_px(board, cam)
        assert np.all(px > 40) and np.all(px < [WIDTH - 40, HEIGHT - 40])


def grid_orderings(board):
    """Index orders of the corner grid under the board's symmetries.

    OpenCV may start its row-major list at any corner of the grid. Each
    choice is a 180-degree turn of the planar board about its normal or about
    one of its in-plane axes, so every one is a rigid motion of the target
    and calibration accepts them all.
    """
    cols, rows = board.inner_corners
    idx = np.arange(rows * cols).reshape(rows, cols)
    return [idx.ravel(), idx[::-1, ::-1].ravel(), idx[::-1, :].ravel(), idx[:, ::-1].ravel()]


def test_corners_are_where_opencv_projects_the_board(views):
    """Texture alignment: every detected corner lies on the projection of the
    board's corner (chessboard_corners(), cv2.projectPoints), listed in one of
    the grid's symmetric orders."""
    board, found = views
    assert all(c is not None for _, c in found), "OpenCV found the board in every view"
    largest, offsets = [], []
    for cam, corners in found:
        ref = true_corners_px(board, cam)
        errors = [corners - ref[order] for order in grid_orderings(board)]
        diff = min(errors, key=lambda d: np.linalg.norm(d, axis=1).max())
        largest.append(np.linalg.norm(diff, axis=1).max())
        offsets.append(np.hypot(*diff.mean(axis=0)))
    print(f"corners vs cv2.projectPoints over {len(found)} views: largest {max(largest):.4f} px (limit {CORNER_MAX_PX}), "
          f"largest mean offset {max(offsets):.4f} px (limit {CORNER_MEAN_PX})")
    assert max(largest) < CORNER_MAX_PX
    assert max(offsets) < CORNER_MEAN_PX


def board_grid(board) -> np.ndarray:
    """A chessboard's inner corners in its own frame (N, 3) float64: a row-major grid of ``square_m``, z = 0 (DESIGN of the target)."""
    cols, rows = board.inner_corners
    i, j = np.meshgrid(np.arange(cols), np.arange(rows))
    return np.stack([i.ravel() * board.square_m, j.ravel() * board.square_m, np.zeros(i.size)], axis=1)


def test_calibration_recovers_the_camera(views):
    board, found = views
    grid = board_grid(board).astype(np.float32)
    image_points = [c.reshape(-1, 1, 2).astype(np.float32) for _, c in found if c is not None]
    assert len(image_points) >= 10
    # k3 is held at its true value 0: the corners reach a normalised radius of
    # only ~0.46, where k3 r^6 is ~1e-2 of k1 r^2 and trades off against k2
    flags = cv2.CALIB_FIX_K3
    rms, K, dist, _, _, sd, _, _ = cv2.calibrateCameraExtended(
        [grid] * len(image_points), image_points, (WIDTH, HEIGHT), None, None, flags=flags)
    dist, sd = dist.ravel(), sd.ravel()
    true = found[0][0]
    print(f"calibration: rms {rms:.4f} px (limit 0.15); fx {K[0, 0]:.3f} (true {true.fx:.3f}, rel. limit 3e-3), "
          f"fy {K[1, 1]:.3f} (true {true.fy:.3f}), cx {K[0, 2]:.3f} (true {true.K[0, 2]:.3f}, limit 1.5 px), "
          f"cy {K[1, 2]:.3f} (true {true.K[1, 2]:.3f}); k1..p2 {dist[:4]} (true {[DISTORTION[n] for n in ('k1', 'k2', 'p1', 'p2')]}, "
          f"limit 3 sd = {3 * sd[4:8]})")
    assert rms < 0.15  # acceptance criterion (issue 2)
    # acceptance criteria: fx, fy within 0.3 %, cx, cy within 1.5 px
    assert K[0, 0] == pytest.approx(true.fx, rel=3e-3)
    assert K[1, 1] == pytest.approx(true.fy, rel=3e-3)
    assert abs(K[0, 2] - true.K[0, 2]) < 1.5 and abs(K[1, 2] - true.K[1, 2]) < 1.5
    assert K[0, 1] == 0.0
    # distortion: within 3 standard deviations of the calibration's own
    # estimate (sd order: fx, fy, cx, cy, k1, k2, p1, p2, k3), and each
    # coefficient determined well enough that this says something (3 sd
    # below the coefficient's size)
    for n, name in enumerate(("k1", "k2", "p1", "p2")):
        truth, est, sigma = DISTORTION[name], dist[n], sd[4 + n]
        assert abs(est - truth) < 3.0 * sigma, (name, est, truth, sigma)
        assert 3.0 * sigma < abs(truth), (name, sigma)
