"""Calibration boards (render.scene.boards): OpenCV's layouts, the board frame, the printed textures, bad input.

References: OpenCV itself. ``cv2.aruco.CharucoBoard`` gives the ChArUco
corner ids and positions (``getChessboardCorners``) and the marker
positions (``getObjPoints``); ``cv2.aruco.ArucoDetector`` reads the markers
back off our texture; ``cv2.findCirclesGrid`` finds the circles on the flat
print in the labels' order; OpenCV's calibration sample gives the
asymmetric grid's object points ``((2 i + j mod 2) s, j s, 0)``. The board
frame is checked against the existing chessboard convention
(``Object.chessboard_corners``). Bad input is refused by ``render check``
with exit status 2 and a line naming the key.
"""

from __future__ import annotations

import math
import subprocess
import sys

import cv2
import numpy as np
import pytest

from render.cli import main
from render.scene import boards
from render.scene.boards import ARUCO_DICTIONARIES, BLACK, WHITE, board_to_world, layout, points_3d, points_world, texture
from render.scene.description import Object
from tests.helpers import ROOT, write


def obj(**fields) -> Object:
    return Object.model_validate(fields)


def charuco(squares=(7, 5), square_m=0.04, marker_m=0.02, dictionary="DICT_4X4_50", **more) -> Object:
    return obj(shape="charuco", squares=list(squares), square_m=square_m, marker_m=marker_m, dictionary=dictionary, **more)


def circles(pattern=(7, 5), spacing_m=0.03, radius_m=0.008, **more) -> Object:
    return obj(shape="circles_grid", pattern=list(pattern), spacing_m=spacing_m, radius_m=radius_m, **more)


# ---------------------------------------------------------------- OpenCV's layouts


@pytest.mark.parametrize("squares, dictionary", [((7, 5), "DICT_4X4_50"), ((9, 7), "DICT_5X5_100"), ((6, 6), "DICT_6X6_250"), ((5, 8), "DICT_APRILTAG_36h11")])
def test_charuco_corners_are_opencvs(squares, dictionary):
    board = charuco(squares, 0.04, 0.024, dictionary)
    ref = boards.charuco_board(board)
    cols, rows = squares
    assert np.array_equal(boards.ids(board), np.arange((cols - 1) * (rows - 1)))
    assert np.allclose(points_3d(board), ref.getChessboardCorners(), atol=1e-7)  # OpenCV stores float32


def test_dictionary_table_is_cv2s():
    for name, (size, bits) in ARUCO_DICTIONARIES.items():
        d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, name))
        assert (d.bytesList.shape[0], d.markerSize) == (size, bits), name


def test_charuco_texture_has_opencvs_squares_and_markers():
    """Squares fall exactly on texel edges; ArucoDetector reads OpenCV's marker ids at OpenCV's positions off the print."""
    board = charuco((5, 4), 0.04, 0.024, "DICT_5X5_100")
    lay, img = layout(board), texture(board)
    t = lay.texel_m
    assert img.shape == (round(lay.height_m / t), round(lay.width_m / t))
    assert set(np.unique(img)) == {np.float32(BLACK), np.float32(WHITE)}
    n = round(board.square_m / t)
    b = board.border_squares * n
    assert np.all(img[:b] == WHITE) and np.all(img[-b:] == WHITE) and np.all(img[:, :b] == WHITE) and np.all(img[:, -b:] == WHITE)
    for y in range(4):
        for x in range(5):
            block = img[b + y * n:b + (y + 1) * n, b + x * n:b + (x + 1) * n]
            if (x + y) % 2 == 0:  # OpenCV's (new) pattern: the top-left square is black
                assert np.all(block == BLACK)
            else:  # white with a marker inside, white along its edges
                assert np.all(block[[0, -1], :] == WHITE) and np.all(block[:, [0, -1]] == WHITE)
    ref = boards.charuco_board(board)
    # each marker's black outline sits where CharucoBoard.getObjPoints() puts it, to the texel
    # (OpenCV's generateImage rounds a marker to whole pixels of its image)
    worst = 0.0
    for k, corners in zip(ref.getIds(), ref.getObjPoints()):
        lo, hi = corners[:, :2].min(axis=0), corners[:, :2].max(axis=0)
        sx, sy = int((lo[0] + hi[0]) / 2 // board.square_m), int((lo[1] + hi[1]) / 2 // board.square_m)
        block = img[b + sy * n:b + (sy + 1) * n, b + sx * n:b + (sx + 1) * n] == BLACK
        rows, cols = np.where(block.any(axis=1))[0], np.where(block.any(axis=0))[0]
        box = np.array([cols[0], rows[0], cols[-1] + 1, rows[-1] + 1]) * t + np.r_[sx, sy, sx, sy] * board.square_m
        worst = max(worst, np.abs(box - np.r_[lo, hi]).max() / t)
    print(f"marker outlines on the print vs CharucoBoard.getObjPoints(): max {worst:.2f} texel (limit 1)")
    assert worst <= 1.0 + 1e-6
    # and ArucoDetector reads OpenCV's ids off the print, each in its own square
    grey = np.where(img == BLACK, 0, 255).astype(np.uint8)
    small = cv2.resize(grey, None, fx=0.25, fy=0.25, interpolation=cv2.INTER_AREA)  # detector-friendly size
    corners, found, _ = cv2.aruco.ArucoDetector(ref.getDictionary()).detectMarkers(small)
    assert found is not None and sorted(found.ravel()) == sorted(ref.getIds())
    for c, k in zip(corners, found.ravel()):
        centre = (c.reshape(4, 2).mean(axis=0) + 0.5) * (t / 0.25) - np.array(lay.origin_m)  # pixel centres -> board frame (m)
        expected = ref.getObjPoints()[list(ref.getIds()).index(k)][:, :2].mean(axis=0)
        assert np.abs(centre - expected).max() < 0.25 * board.square_m


@pytest.mark.parametrize("asymmetric, pattern", [(False, (7, 5)), (True, (4, 9))])
def test_circle_centroids_are_the_labels_and_findcirclesgrid_agrees(asymmetric, pattern):
    board = circles(pattern, 0.02, 0.006, asymmetric=asymmetric)
    lay, img = layout(board), texture(board)
    cols, rows = pattern
    i, j = np.meshgrid(np.arange(cols), np.arange(rows))
    x = (2 * i + j % 2) * 0.02 if asymmetric else i * 0.02
    assert np.allclose(lay.points[:, :2], np.stack([x.ravel(), (j * 0.02).ravel()], axis=1))
    count, labels, stats, centroids = cv2.connectedComponentsWithStats((img == BLACK).astype(np.uint8))
    assert count - 1 == cols * rows
    t = lay.texel_m
    measured = (centroids[1:] + 0.5) * t - np.array(lay.origin_m)  # texel centres -> board frame
    order = [int(np.argmin(np.linalg.norm(measured - p[:2], axis=1))) for p in lay.points]
    err = np.abs(measured[order] - lay.points[:, :2]).max()
    print(f"circle centroids on the print vs labels: max {err / t:.2e} texel (limit 1e-9)")
    assert err < 1e-9 * t + 1e-12
    r_texels = stats[1:, cv2.CC_STAT_WIDTH] / 2
    assert np.allclose(r_texels, board.radius_m / t, atol=1.0)
    grey = np.where(img == BLACK, 0, 255).astype(np.uint8)
    small = cv2.resize(grey, None, fx=1 / 8, fy=1 / 8, interpolation=cv2.INTER_AREA)
    ok, found = cv2.findCirclesGrid(small, tuple(pattern), flags=cv2.CALIB_CB_ASYMMETRIC_GRID if asymmetric else cv2.CALIB_CB_SYMMETRIC_GRID)
    assert ok
    found_m = (found.reshape(-1, 2) + 0.5) * 8 * t - np.array(lay.origin_m)
    assert np.abs(found_m - lay.points[:, :2]).max() < 0.1 * 8 * t  # the labels' order, within 0.1 detector pixel


# ---------------------------------------------------------------- the board frame


def _pose(**more) -> dict:
    return {"position": [0.3, -0.2, 1.1], "rotation_deg": [20.0, -35.0, 50.0], **more}


def test_chessboard_labels_follow_the_chessboard_convention():
    board = obj(shape="chessboard", inner_corners=[9, 6], square_m=0.04, **_pose())
    assert np.allclose(points_world(board), board.chessboard_corners(), atol=1e-12)
    cols = 9
    p = points_3d(board)
    assert np.allclose(p[1] - p[0], [0.04, 0.0, 0.0]) and np.allclose(p[cols] - p[0], [0.0, 0.04, 0.0])


@pytest.mark.parametrize("board", [
    charuco(**_pose()), circles(**_pose()), circles(asymmetric=True, margin_m=0.01, **_pose()),
    obj(shape="chessboard", inner_corners=[5, 4], square_m=0.03, border_squares=2, **_pose()),
], ids=["charuco", "circles", "acircles", "chessboard"])
def test_board_frame_is_rigid_centred_and_faces_local_z(board):
    m = board_to_world(board)
    R = m[:3, :3]
    assert np.allclose(R.T @ R, np.eye(3)) and math.isclose(np.linalg.det(R), 1.0)
    local = board.rotation_matrix()
    assert np.allclose(R[:, 0], local[:, 0]) and np.allclose(R[:, 1], -local[:, 1]) and np.allclose(R[:, 2], -local[:, 2])
    lay = layout(board)
    centre_b = np.array([lay.width_m / 2 - lay.origin_m[0], lay.height_m / 2 - lay.origin_m[1], 0.0])
    assert np.allclose(R @ centre_b + m[:3, 3], board.position)  # the print's centre is the object's origin
    # every label lies on the print, inside its margin
    p = lay.points
    assert np.all(p[:, 0] + lay.origin_m[0] > 0) and np.all(p[:, 0] + lay.origin_m[0] < lay.width_m)
    assert np.all(p[:, 1] + lay.origin_m[1] > 0) and np.all(p[:, 1] + lay.origin_m[1] < lay.height_m)
    assert np.allclose(points_world(board), points_3d(board) @ R.T + m[:3, 3])


def test_scale_prints_the_board_larger():
    a, b = charuco(**_pose()), charuco(**_pose(scale=[2.0, 2.0, 1.0]))
    assert np.allclose(points_3d(b), 2 * points_3d(a))
    assert np.allclose(board_to_world(a)[:3, :3], board_to_world(b)[:3, :3])  # the same rigid rotation; the origin (a corner) moves out
    wa, wb = points_world(a), points_world(b)
    assert np.allclose(wb - np.asarray(a.position), 2 * (wa - np.asarray(a.position)))


def test_circles_margin_is_whole_texels():
    board = circles(margin_m=0.0123)
    lay = layout(board)
    t = lay.texel_m
    assert math.isclose(lay.origin_m[0] / t, round(lay.origin_m[0] / t), abs_tol=1e-9)
    assert abs(lay.origin_m[0] - (board.radius_m + 0.0123)) <= t / 2 + 1e-12
    assert board.radius_m / t >= boards.TEXELS_PER_RADIUS - 1e-9


# ---------------------------------------------------------------- bad input: exit 2, the key named

BAD = [
    ('shape = "charuco"\nsquares = [7, 5]\nsquare_m = 0.04\nmarker_m = 0.02\ndictionary = "DICT_9X9_50"', "dictionary", "unknown cv2.aruco dictionary"),
    ('shape = "charuco"\nsquares = [7, 5]\nsquare_m = 0.04\nmarker_m = 0.04\ndictionary = "DICT_4X4_50"', "marker_m", "smaller than its square"),
    ('shape = "charuco"\nsquares = [7, 5]\nsquare_m = 0.04\nmarker_m = 0.05\ndictionary = "DICT_4X4_50"', "marker_m", "smaller than its square"),
    ('shape = "charuco"\nsquares = [11, 11]\nsquare_m = 0.04\nmarker_m = 0.02\ndictionary = "DICT_4X4_50"', "dictionary", "needs 60"),
    ('shape = "charuco"\nsquares = [7, 5]\nsquare_m = 0.0\nmarker_m = 0.02\ndictionary = "DICT_4X4_50"', "square_m", "must be > 0"),
    ('shape = "charuco"\nsquares = [7, 5]\nsquare_m = 0.04\nmarker_m = -0.02\ndictionary = "DICT_4X4_50"', "marker_m", "must be > 0"),
    ('shape = "charuco"\nsquares = [1, 5]\nsquare_m = 0.04\nmarker_m = 0.02\ndictionary = "DICT_4X4_50"', "squares[0]", "must be >= 2"),
    ('shape = "charuco"\nsquares = [7, 5]\nsquare_m = 0.04\nmarker_m = 0.02', "dictionary", "required"),
    ('shape = "charuco"\nsquares = [7, 5]\nsquare_m = 0.04\nmarker_m = 0.02\ndictionary = "DICT_4X4_50"\nasymmetric = true', "asymmetric", "does not apply"),
    ('shape = "charuco"\nsquares = [7, 5]\nsquare_m = 0.04\nmarker_m = 0.02\ndictionary = "DICT_4X4_50"\nmaterial = { color = [1.0, 0.0, 0.0] }', "material", "printed"),
    ('shape = "circles_grid"\npattern = [7, 5]\nspacing_m = 0.0\nradius_m = 0.005', "spacing_m", "must be > 0"),
    ('shape = "circles_grid"\npattern = [7, 5]\nspacing_m = 0.02\nradius_m = -0.005', "radius_m", "must be > 0"),
    ('shape = "circles_grid"\npattern = [7, 5]\nspacing_m = 0.02\nradius_m = 0.01', "radius_m", "overlap"),
    # centres of an asymmetric grid are s sqrt(2) apart: 2 r = 0.029 > 0.0283
    ('shape = "circles_grid"\npattern = [4, 9]\nspacing_m = 0.02\nradius_m = 0.0145\nasymmetric = true', "radius_m", "overlap"),
    ('shape = "circles_grid"\npattern = [7, 5]\nspacing_m = 0.02\nradius_m = 0.005\nmargin_m = -0.01', "margin_m", "must be >= 0"),
    ('shape = "circles_grid"\npattern = [7, 5]\nspacing_m = 0.02\nradius_m = 0.005\nmarker_m = 0.01', "marker_m", "does not apply"),
]
CONFIG = """
[scene]
file = "scene.toml"
[camera]
width = 64
height = 48
fx = 60.0
position = [0.0, 0.0, 1.0]
look_at = [0.0, 0.0, 0.0]
"""


@pytest.mark.parametrize("fields, key, says", BAD, ids=[f"{k}-{i}" for i, (_, k, _) in enumerate(BAD)])
def test_bad_board_exits_2_naming_the_key(fields, key, says, tmp_path, capsys):
    scene = write(tmp_path / "scene.toml", f'[[objects]]\nname = "board"\n{fields}\n')
    config = write(tmp_path / "c.toml", CONFIG)
    status = main(["check", str(config)])
    err = capsys.readouterr().err
    assert status == 2, err
    assert err.splitlines() == [line for line in err.splitlines() if line.startswith(f"{scene}: objects[0].{key}: ")] and len(err.splitlines()) == 1, err
    assert says in err, err


def test_bad_override_names_the_config_key(tmp_path, capsys):
    """A config override brings the problem in: the line names the config and scene.objects.<name>.<field>."""
    config = write(tmp_path / "c.toml", CONFIG.replace('"scene.toml"', f'"{ROOT / "scenes" / "charuco.toml"}"')
                   + '[scene.objects.board]\ndictionary = "DICT_APRILTAG_16h5"\n')
    status = main(["check", str(config)])
    err = capsys.readouterr().err
    assert status == 2
    assert err.startswith(f"{config}: scene.objects.board.dictionary: DICT_APRILTAG_16h5 has 30 markers; a 9 x 7 ChArUco board needs 31"), err
    ok = write(tmp_path / "ok.toml", CONFIG.replace('"scene.toml"', f'"{ROOT / "scenes" / "charuco.toml"}"'))
    assert main(["check", str(ok)]) == 0


def test_bad_board_exits_2_from_the_command(tmp_path):
    """End to end: the installed command's process exits 2 and writes nothing."""
    write(tmp_path / "scene.toml", '[[objects]]\nname = "board"\n' + BAD[0][0] + "\n")
    config = write(tmp_path / "c.toml", CONFIG)
    out = tmp_path / "out"
    p = subprocess.run([sys.executable, "-m", "render.cli", "image", str(config), "--out", str(out)], capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and "objects[0].dictionary: unknown cv2.aruco dictionary 'DICT_9X9_50'" in p.stderr, p.stderr
    assert not out.exists()


@pytest.mark.parametrize("board", [charuco(**_pose()), circles(asymmetric=True, margin_m=0.01)], ids=["charuco", "acircles"])
def test_a_dumped_board_loads_again(board):
    """Datasets compare and rebuild scenes from dumps (defaults included): a board survives the round trip."""
    again = Object.model_validate(board.model_dump(exclude_none=True))
    assert again == board and np.array_equal(texture(again), texture(board))
