"""Rendered calibration boards: OpenCV's detectors find the corners where the frame's JSON labels them.

References: OpenCV's own detectors, run on our renders and compared with
the ``"boards"`` block of each frame's metadata (labels projected through
``CameraModel.project``): ``cv2.aruco.CharucoDetector`` (ChArUco corners
and their ids), ``cv2.findChessboardCornersSB`` and ``cv2.findCirclesGrid``.
Occlusion and out-of-image flags are checked against analytic geometry (a
segment-sphere test from the camera centre, the image rectangle).

Protocol (where detection is reliable and sub-pixel accurate): the detectors
see the linear radiance as an 8-bit grey image (white paper 217 DN: what a
linear camera gives, not the sRGB PNG, whose gamma biases sub-pixel corner
fits by up to ~0.1 px: measured 0.11 px with findChessboardCornersSB on the
PNG against 0.05 px on the linear image), blurred with a Gaussian of sigma
1 px (the box pixel filter leaves edges one pixel sharp, and cornerSubPix
then has a pixel-phase bias of up to 0.12 px, measured on synthetic
box-filtered junctions; the blur is symmetric, so it moves no corner), 64
spp. ChArUco: 62 px squares, markers half a square (DICT_4X4_50: 5 px per
marker bit), so that CharucoDetector's refinement window (at most 10 px, set
by the distance to the nearest marker corner) holds no marker edge; its
sub-pixel stopping accuracy is set to 0.001 px (the default, 0.1 px, stops
early). Every camera has fx != fy, an off-centre principal point and
Brown-Conrady distortion, so the labels go through the full camera model.
"""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from render.api import load_config
from render.engine.probe import first_hits
from render.frame import FramePipeline, board_labels, write_frame
from render.scene.boards import charuco_board
from tests.helpers import ROOT, write

#: detected against labelled positions (the acceptance limit of issue 10)
LIMIT_PX = 0.1
SPP = 64
BLUR_SIGMA_PX = 1.0
LIGHT = '\n[[lights]]\ntype = "constant"\nradiance = [1.0, 1.0, 1.0]\n'
CHARUCO = 'name = "board"\nshape = "charuco"\nsquares = [7, 5]\nsquare_m = 0.04\nmarker_m = 0.02\ndictionary = "DICT_4X4_50"\n'
DISTORTION = {"k1": -0.1, "k2": 0.02, "p1": 0.0008, "p2": -0.0006}


def camera(width, height, fx, position, look_at=(0.0, 0.0, 0.0), **more) -> dict:
    return {"width": width, "height": height, "fx": fx, "fy": 0.97 * fx, "cx": width / 2 + 11.5, "cy": height / 2 - 12.0,
            "position": list(position), "look_at": list(look_at), "distortion": dict(DISTORTION), **more}


def render(scene, cameras, spp=SPP):
    """Frames of ``scene`` (a file) seen by each ``[camera]`` table, through one loaded scene."""
    configs = [{"scene": {"file": str(scene)}, "camera": cam, "render": {"spp": spp, "max_depth": 2}} for cam in cameras]
    loaded = [load_config(c) for c in configs]
    pipeline = FramePipeline(loaded[0])
    return [pipeline.frame(lc, i) for i, lc in enumerate(loaded)], loaded


def detector_image(frame) -> np.ndarray:
    """The linear radiance as an 8-bit grey image, blurred by BLUR_SIGMA_PX (the protocol above)."""
    grey = np.clip(frame.radiance.mean(axis=2) * 255.0, 0, 255).round().astype(np.uint8)
    return cv2.GaussianBlur(grey, (0, 0), BLUR_SIGMA_PX)


def errors_px(found, labelled) -> np.ndarray:
    return np.linalg.norm(np.asarray(found, float).reshape(-1, 2) - np.asarray(labelled, float), axis=1)


def report(what, err):
    rms = float(np.sqrt(np.mean(err ** 2)))
    print(f"{what}: {err.size} points, max {err.max():.3f} px, RMS {rms:.3f} px (limit {LIMIT_PX} px)")
    return err.max()


def test_charuco_detector_finds_the_labelled_corners_and_ids(tmp_path):
    scene = write(tmp_path / "charuco.toml", "[[objects]]\n" + CHARUCO + LIGHT)
    poses = [(0.12, -0.09, 0.5), (-0.15, 0.1, 0.5)]
    frames, loaded = render(scene, [camera(800, 600, 780.0, p) for p in poses])
    board = charuco_board(loaded[0].scene.object("board"))
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMinAccuracy = 0.001
    params.cornerRefinementMaxIterations = 100
    detector = cv2.aruco.CharucoDetector(board, cv2.aruco.CharucoParameters(), params)
    worst = 0.0
    for frame, pose in zip(frames, poses):
        labels = frame.metadata["boards"]["board"]
        assert labels["ids"] == list(range(24)) and labels["shape"] == "charuco"
        assert np.allclose(labels["points_3d"], board.getChessboardCorners(), atol=1e-7)
        visible = np.array(labels["visible"])
        assert visible.all()  # the whole board is in view, nothing in front
        corners, ids, _, marker_ids = detector.detectBoard(detector_image(frame))
        assert ids is not None and len(ids) == visible.sum(), f"found {0 if ids is None else len(ids)} of {visible.sum()} corners"
        ids = ids.ravel()
        uv = np.array(labels["points_2d"])[ids]
        worst = max(worst, report(f"CharucoDetector at {pose} ({len(marker_ids)} markers)", errors_px(corners, uv)))
    assert worst < LIMIT_PX


def test_chessboard_sb_finds_the_labelled_corners():
    frames, loaded = render(ROOT / "scenes" / "checkerboard.toml", [camera(640, 480, 620.0, (0.12, -0.09, 0.6))])
    labels = frames[0].metadata["boards"]["board"]
    assert labels["ids"] == list(range(54)) and all(labels["visible"])
    assert np.allclose(np.array(labels["points_3d"])[[0, 1, 9]], [[0, 0, 0], [0.04, 0, 0], [0, 0.04, 0]])
    img = detector_image(frames[0])
    ok, corners = cv2.findChessboardCornersSB(img, (9, 6), flags=cv2.CALIB_CB_ACCURACY)
    assert ok
    uv = np.array(labels["points_2d"])
    # the labels are in findChessboardCorners' order; SB may list the grid from the
    # other end (a 180-degree turn of the board, which calibration accepts alike)
    candidates = [(errors_px(corners, uv), "the labels' order"), (errors_px(corners, uv[::-1]), "reversed")]
    err, order = min(candidates, key=lambda c: c[0].max())
    assert report(f"findChessboardCornersSB ({order})", err) < LIMIT_PX
    ok, classic = cv2.findChessboardCorners(img, (9, 6))
    assert ok and errors_px(classic, uv).max() < 1.0  # findChessboardCorners (before cornerSubPix): the labels' order


@pytest.mark.parametrize("asymmetric, pattern, spacing_m, radius_m", [(False, (7, 5), 0.03, 0.008), (True, (4, 9), 0.02, 0.006)],
                         ids=["symmetric", "asymmetric"])
def test_find_circles_grid_finds_the_labelled_centres(asymmetric, pattern, spacing_m, radius_m, tmp_path):
    scene = write(tmp_path / "circles.toml", f'[[objects]]\nname = "grid"\nshape = "circles_grid"\npattern = {list(pattern)}\n'
                  f"spacing_m = {spacing_m}\nradius_m = {radius_m}\nasymmetric = {str(asymmetric).lower()}\n{LIGHT}")
    frames, _ = render(scene, [camera(640, 480, 620.0, (0.08, -0.05, 0.45))])
    labels = frames[0].metadata["boards"]["grid"]
    assert all(labels["visible"]) and len(labels["ids"]) == pattern[0] * pattern[1]
    flags = cv2.CALIB_CB_ASYMMETRIC_GRID if asymmetric else cv2.CALIB_CB_SYMMETRIC_GRID
    ok, centres = cv2.findCirclesGrid(detector_image(frames[0]), pattern, flags=flags)
    assert ok
    err = errors_px(centres, labels["points_2d"])  # in the labels' order
    assert report(f"findCirclesGrid ({'asymmetric' if asymmetric else 'symmetric'} {pattern[0]} x {pattern[1]})", err) < LIMIT_PX


# ---------------------------------------------------------------- visibility

SPHERE_CENTRE, SPHERE_RADIUS = np.array([0.03, 0.01, 0.12]), 0.035


def analytic_flags(frame, labels, cam):
    """In the image (the pixel rectangle's outer edges) and not behind the sphere (segment camera -> corner)."""
    uv = np.array([p if p is not None else [np.nan, np.nan] for p in labels["points_2d"]])
    inside = (uv[:, 0] >= -0.5) & (uv[:, 0] <= cam.width - 0.5) & (uv[:, 1] >= -0.5) & (uv[:, 1] <= cam.height - 0.5)
    m = np.array(labels["board_to_world"])
    world = np.array(labels["points_3d"]) @ m[:3, :3].T + m[:3, 3]
    c = cam.centre
    d = world - c
    f = c - SPHERE_CENTRE
    a, b, q = np.sum(d * d, axis=1), 2 * d @ f, f @ f - SPHERE_RADIUS ** 2
    disc = b * b - 4 * a * q
    root = np.sqrt(np.maximum(disc, 0))
    t1, t2 = (-b - root) / (2 * a), (-b + root) / (2 * a)
    hidden = (disc > 0) & (((t1 > 0) & (t1 < 1)) | ((t2 > 0) & (t2 < 1)))
    return inside, hidden


def test_occluded_and_out_of_image_corners_are_flagged(tmp_path):
    """A sphere in front of the board hides some corners, the image's edge cuts others off."""
    scene = write(tmp_path / "occluded.toml", "[[objects]]\n" + CHARUCO + "\n[[objects]]\nname = \"ball\"\nshape = \"sphere\"\n"
                  f"radius = {SPHERE_RADIUS}\nposition = {SPHERE_CENTRE.tolist()}\n" + LIGHT)
    cams = [camera(240, 180, 420.0, (0.06, 0.02, 0.40), look_at=(0.04, 0.0, 0.0)),  # the board's left column beyond the image's edge
            camera(240, 180, 260.0, (-0.02, -0.03, -0.45))]  # from behind: the print faces away
    frames, loaded = render(scene, cams, spp=1)
    front = frames[0].metadata["boards"]["board"]
    inside, hidden = analytic_flags(frames[0], front, loaded[0].camera)
    visible = np.array(front["visible"])
    assert np.array_equal(np.array(front["in_image"]), inside)
    assert np.array_equal(visible, inside & ~hidden)
    n_out, n_hidden, n_visible = int((~inside).sum()), int((inside & hidden).sum()), int(visible.sum())
    print(f"front view: {n_visible} visible, {n_hidden} behind the sphere, {n_out} outside the image (of {len(visible)}), all as analytic geometry says")
    assert n_out >= 3 and n_hidden >= 3 and n_visible >= 6
    # the ground truth at the nearest pixel agrees where the sphere's outline is not within 1.5 px
    gt_id = frames[0].ground_truth["id"]
    uv = np.array([p for p in front["points_2d"]])
    cam = loaded[0].camera
    sphere_px = cam.project(SPHERE_CENTRE[None])[0]
    for k in np.flatnonzero(inside):
        u, v = np.clip(np.round(uv[k]).astype(int), 0, [cam.width - 1, cam.height - 1])
        if abs(np.linalg.norm(uv[k] - sphere_px) - cam.fx * SPHERE_RADIUS / np.linalg.norm(SPHERE_CENTRE - cam.centre)) > 3.0:
            assert gt_id[v, u] == (1 if visible[k] else 2)
    back = frames[1].metadata["boards"]["board"]
    assert any(back["in_image"]) and not any(back["visible"])


def test_corners_behind_the_camera_are_not_visible(tmp_path):
    """A camera just above the board looking along it: the corners behind it project (mirrored) but are not seen."""
    scene = write(tmp_path / "board.toml", "[[objects]]\n" + CHARUCO + LIGHT)
    cam = {**camera(160, 120, 80.0, (0.0, 0.0, 0.02), look_at=(0.5, 0.0, -0.05)), "up": [0.0, 0.0, 1.0]}
    frames, loaded = render(scene, [cam], spp=1)
    labels = frames[0].metadata["boards"]["board"]
    depth = loaded[0].camera.depth(np.array(labels["points_3d"]) @ np.array(labels["board_to_world"])[:3, :3].T
                                   + np.array(labels["board_to_world"])[:3, 3])
    visible = np.array(labels["visible"])
    assert (depth < 0).any() and (depth > 0).any()
    assert not visible[depth < 0].any()
    assert visible[(depth > 0) & np.array(labels["in_image"])].all()


def test_probe_rays_hit_what_ground_truth_sees(tmp_path):
    """first_hits at the pixel centres agrees with the ground-truth pass (same rays, same scene)."""
    scene = write(tmp_path / "board.toml", "[[objects]]\n" + CHARUCO + LIGHT)
    loaded = load_config({"scene": {"file": str(scene)}, "camera": camera(40, 30, 40.0, (0.05, 0.02, 0.4)), "render": {"spp": 1}})
    pipeline = FramePipeline(loaded)
    frame = pipeline.frame(loaded)
    v, u = np.mgrid[0:30, 0:40]
    hits = first_hits(pipeline.engine, np.stack([u.ravel(), v.ravel()], axis=1))
    assert np.array_equal(hits.instance_id.reshape(30, 40), frame.ground_truth["id"])
    on = frame.ground_truth["id"] > 0
    assert np.allclose(hits.point.reshape(30, 40, 3)[on], frame.ground_truth["position"][on], atol=1e-5)


def test_json_has_boards_only_when_the_scene_has_one(tmp_path):
    scene = write(tmp_path / "board.toml", "[[objects]]\n" + CHARUCO + LIGHT)
    frames, loaded = render(scene, [camera(40, 30, 40.0, (0.0, 0.0, 0.4))], spp=1)
    files = write_frame(frames[0], tmp_path / "out", "f")
    written = json.loads(files["json"].read_text())
    assert written["boards"] == json.loads(json.dumps(frames[0].metadata["boards"]))
    assert list(written).index("boards") == list(written).index("scene") + 1
    flat = load_config({"scene": {"file": str(ROOT / "scenes" / "flat_field.toml")}, "camera": camera(16, 12, 20.0, (0.0, 0.0, 0.0), (0.0, 0.0, 1.0)),
                        "render": {"spp": 1}})
    assert "boards" not in FramePipeline(flat).frame(flat).metadata
    assert board_labels(flat.scene, flat.camera, None) is None
