"""``render demo distortion``: barrel and pincushion distortion bend straight lines; ``cv2.undistort`` straightens them.

The lecture: a real lens maps a ray at normalised position ``(x, y)`` to
``(x, y) (1 + k1 r^2 + k2 r^4 + ...)`` (Brown-Conrady, OpenCV's order and
meaning), so straight lines that do not pass through the centre bow:
outwards for ``k1 < 0`` (barrel), inwards for ``k1 > 0`` (pincushion).
The demo renders a chessboard (``scenes/demos/chessboard_wall.toml``, the straight
grid) and a town-house front (``scenes/demos/town_house.toml``, the photograph)
through the config's pinhole camera with each of ``[demo] k1``.

**What is measured.** ``cv2.findChessboardCornersSB`` finds the board's
inner corners in each rendered picture (8-bit, as a photograph would be).
The *sagitta* of a grid line is the largest distance of its corners from
the straight chord through its two end corners, positive when the line
bows away from the picture's centre
(:func:`render.demo.measure.sagitta`); the demo measures it on the
outermost grid line at the top and at the left. Then ``cv2.undistort``
with the ``K`` and ``dist`` of the frame's JSON maps the picture back to a
distortion-free one; the corners found there must lie on straight lines
again (sagitta 0).

**Predicted.** The same sagitta computed from the corners' positions
through the camera model (``points_2d`` of the frame's JSON: the board's
corners projected with ``K`` and ``dist``, as ``cv2.projectPoints`` does);
0 after ``cv2.undistort``.

**Tolerance** (:data:`TOLERANCE_PX`). OpenCV finds the corners of these
renders within 0.06 px rms at the ``--quick`` size (640 px, 8 spp) and
0.04 px at the full size (960 px, 16 spp), measured against the JSON's
``points_2d``; the error depends on each corner's sub-pixel phase, not on
the Monte Carlo noise, which the head-on light keeps at 0.3 %. The
parabola through 9 corners (a column) turns a corner error sigma into a
sagitta error of 0.56 sigma (0.41 through the 15 of a row), so a sagitta is
good to about 0.035 px, and the worst of the 20 in the table to about 3
sigma, 0.1 px (the worst seen over six seeds at ``--quick``: 0.11 px).
``cv2.undistort`` resamples bilinearly, which adds a little to that. The
tolerance is 0.2 px.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated, Optional

import numpy as np
from pydantic import Field

from ..validation import Distinct
from .base import Outcome, PictureCfg, Row, find_object, picture_problems, picture_variant, raise_problems, render_all
from .measure import sagitta
from .plot import ACCENT, formula_box, new_figure, show_picture

NAME = "distortion"
CONCEPT = "barrel and pincushion distortion of straight lines, undone by cv2.undistort"
#: |measured - predicted| sagitta accepted (pixels; module docstring)
TOLERANCE_PX = 0.2
#: the board's outer squares must stay this far (pixels) inside the picture for the detector
EDGE_MARGIN_PX = 4.0


class Cfg(PictureCfg):
    """``[demo]`` of ``render demo distortion`` (and the photograph's keys, :class:`~render.demo.base.PictureCfg`)."""

    #: one rendering per value of k1 (the other coefficients as the config gives them)
    k1: Annotated[list[float], Field(min_length=2, max_length=9), Distinct] = [-0.25, -0.12, 0.0, 0.12, 0.25]
    #: the chessboard object of the config's scene
    board: str = "board"
    #: the values of k1 shown as photographs (default: the smallest, 0 or the nearest, the largest)
    picture_k1: Optional[Annotated[list[float], Field(min_length=1, max_length=4)]] = None


@dataclass
class Setting:
    """One value of k1: the board's config and the photograph's."""

    k1: float
    loaded: object
    picture: Optional[object]


def _board(scene, name):
    obj, problem = find_object(scene, name, "demo.board")
    if problem:
        return None, problem
    if obj.shape != "chessboard":
        return None, f"demo.board: {name!r} must be a chessboard (got a {obj.shape})"
    return obj, None


def _grid_world(obj) -> np.ndarray:
    """World positions of the inner corners, (rows, cols, 3): row 0 at the top of the print, column 0 at its left."""
    from ..scene.boards import points_world

    cols, rows = obj.inner_corners
    return points_world(obj).reshape(rows, cols, 3)


def _outer_world(obj) -> np.ndarray:
    """The inner grid widened by one square: the board's outermost square corners (the detector needs them in view)."""
    from ..scene.boards import board_to_world

    cols, rows = obj.inner_corners
    s = obj.square_m
    corners = np.array([[-s, -s, 0.0], [cols * s, -s, 0.0], [cols * s, rows * s, 0.0], [-s, rows * s, 0.0]])
    i, j = np.meshgrid(np.linspace(-s, cols * s, 4 * cols), np.linspace(-s, rows * s, 4 * rows))
    ring = np.concatenate([corners, np.stack([i.ravel(), j.ravel(), np.zeros(i.size)], axis=1)])
    ring = ring[(np.isclose(ring[:, 0], -s) | np.isclose(ring[:, 0], cols * s) | np.isclose(ring[:, 1], -s) | np.isclose(ring[:, 1], rows * s))]
    M = board_to_world(obj)
    return (M[:3, :3] @ ring.T).T + M[:3, 3]


def _picture_k1(cfg) -> list[float]:
    if cfg.picture_k1 is not None:
        return list(cfg.picture_k1)
    ks = sorted(cfg.k1)
    middle = min(ks, key=abs)
    return list(dict.fromkeys([ks[0], middle, ks[-1]]))


def prepare(ctx) -> list[Setting]:
    cfg, loaded = ctx.cfg, ctx.loaded
    cam = loaded.camera
    problems = []
    if cam.model not in ("pinhole", "thin_lens"):
        problems.append(f"camera.model: Brown-Conrady distortion is a perspective camera's (pinhole or thin_lens; got {cam.model!r})")
    if loaded.scene is None:
        problems.append("scene.file: the distortion demo needs a scene in our TOML format (its chessboard), not Mitsuba XML")
    raise_problems(problems, ctx)
    board, bad = _board(loaded.scene, cfg.board)
    if bad:
        raise_problems([bad], ctx)
    if cfg.picture_k1 is not None:
        for i, k in enumerate(cfg.picture_k1):
            if k not in cfg.k1:
                problems.append(f"demo.picture_k1[{i}]: must be one of demo.k1 (got {k})")
    problems.extend(picture_problems(cfg))
    raise_problems(problems, ctx)
    outer = _outer_world(board)
    shown = _picture_k1(cfg)
    settings = []
    for i, k1 in enumerate(cfg.k1):
        key = f"demo.k1[{i}]"
        lk = ctx.variant({"camera.distortion.k1": k1}, keys={"camera.distortion.k1": key})
        c = lk.camera
        if not np.all(c.depth(outer) > 0):
            problems.append(f"{key}: the board is not in front of the camera")
            continue
        uv = c.project(outer)
        m = EDGE_MARGIN_PX
        inside = (uv[:, 0] >= m - 0.5) & (uv[:, 0] <= c.width - 0.5 - m) & (uv[:, 1] >= m - 0.5) & (uv[:, 1] <= c.height - 0.5 - m)
        if not inside.all():
            what = "pincushion pushes them outwards" if k1 > 0 else "move the camera back or shrink the board"
            problems.append(f"{key}: at k1 = {k1:g} the board's outermost squares leave the picture ({what}): "
                            f"the corner detector needs the whole board in view, {m:g} px from the edges")
        picture = None
        if cfg.picture_scene is not None and k1 in shown:
            picture = picture_variant(ctx, {"camera.distortion.k1": k1}, keys={"camera.distortion.k1": key})
        settings.append(Setting(k1, lk, picture))
    raise_problems(problems, ctx)
    return settings


def _gray8(image: np.ndarray) -> np.ndarray:
    import cv2

    return cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_RGB2GRAY)


def detect(gray: np.ndarray, pattern: tuple[int, int]) -> Optional[np.ndarray]:
    """Inner corners of the board, (rows, cols, 2), row 0 at the top, column 0 at the left; ``None`` if not found.

    ``cv2.findChessboardCornersSB`` finds the board; ``cv2.cornerSubPix``
    refines every corner in a window of about 0.6 of a square (the usual
    OpenCV calibration practice: it halves the detector's 0.1 px error on
    these pictures).
    """
    import cv2

    ok, corners = cv2.findChessboardCornersSB(gray, pattern, flags=cv2.CALIB_CB_EXHAUSTIVE | cv2.CALIB_CB_ACCURACY)
    if not ok:
        return None
    cols, rows = pattern
    g = corners.reshape(rows, cols, 2).astype(np.float64)
    square = float(np.median(np.linalg.norm(np.diff(g, axis=1), axis=2)))
    half = int(min(12, max(3, round(0.3 * square))))
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 100, 1e-4)
    g = cv2.cornerSubPix(gray, g.reshape(-1, 1, 2).astype(np.float32), (half, half), (-1, -1), criteria).reshape(rows, cols, 2).astype(np.float64)
    if g[0, :, 1].mean() > g[-1, :, 1].mean():
        g = g[::-1]
    if g[:, 0, 0].mean() > g[:, -1, 0].mean():
        g = g[:, ::-1]
    return g


def line_sagittas(grid: np.ndarray, centre) -> dict:
    """Sagittas (pixels) of the top row and the left column of a corner grid (rows, cols, 2)."""
    return {"top": sagitta(grid[0], centre), "left": sagitta(grid[:, 0], centre)}


def predicted_grid(frame, board_name: str, pattern: tuple[int, int]) -> np.ndarray:
    """The corners of the frame's JSON (``boards.<name>.points_2d``, through K and dist), (rows, cols, 2)."""
    cols, rows = pattern
    g = np.array(frame.metadata["boards"][board_name]["points_2d"], np.float64).reshape(rows, cols, 2)
    if g[0, :, 1].mean() > g[-1, :, 1].mean():
        g = g[::-1]
    if g[:, 0, 0].mean() > g[:, -1, 0].mean():
        g = g[:, ::-1]
    return g


def undistorted(frame) -> np.ndarray:
    """``cv2.undistort`` of the frame's picture with the K and dist of its JSON (same K for the output)."""
    import cv2

    K = np.array(frame.metadata["camera"]["K"], np.float64)
    dist = np.array(frame.metadata["camera"]["dist"], np.float64)
    return cv2.undistort(np.ascontiguousarray(frame.image), K, dist)


def run(ctx, settings: list[Setting], progress=None) -> Outcome:
    from ..errors import EngineError

    cfg = ctx.cfg
    board = ctx.loaded.scene.object(cfg.board)
    pattern = tuple(board.inner_corners)
    boards = [s.loaded for s in settings]
    pictures = [s.picture for s in settings if s.picture is not None]
    total = len(boards) + len(pictures)
    frames = render_all(boards, progress, total=total)
    photo_frames = render_all(pictures, progress, first_index=len(boards), done_before=len(boards), total=total) if pictures else []
    rows, results = [], []
    for s, fr in zip(settings, frames):
        cam = s.loaded.camera
        centre = (cam.K[0, 2], cam.K[1, 2])
        found = detect(_gray8(fr.image), pattern)
        if found is None:
            raise EngineError(f"demo distortion: cv2.findChessboardCornersSB found no {pattern[0]} x {pattern[1]} board at k1 = {s.k1:g}")
        pred = predicted_grid(fr, cfg.board, pattern)
        und = undistorted(fr)
        found_u = detect(_gray8(und), pattern)
        if found_u is None:
            raise EngineError(f"demo distortion: cv2.findChessboardCornersSB found no board in the undistorted picture at k1 = {s.k1:g}")
        sm, sp, su = line_sagittas(found, centre), line_sagittas(pred, centre), line_sagittas(found_u, centre)
        results.append({"k1": s.k1, "found": found, "predicted": pred, "undistorted": und, "found_undistorted": found_u,
                        "sagitta": sm, "sagitta_predicted": sp, "sagitta_undistorted": su,
                        "corner_rms_px": float(np.sqrt(np.mean(np.sum((found - pred) ** 2, axis=2))))})
        for line in ("top", "left"):
            rows.append(Row(f"sagitta of the {line} grid line, k1 = {s.k1:g}", sp[line], sm[line], "px", TOLERANCE_PX))
        for line in ("top", "left"):
            rows.append(Row(f"sagitta of the {line} grid line after cv2.undistort, k1 = {s.k1:g}", 0.0, su[line], "px", TOLERANCE_PX))
    fig = distortion_figure(ctx, settings, frames, photo_frames, results, rows)
    bent = [r for r in rows if "undistort" not in r.quantity]
    straight = [r for r in rows if "undistort" in r.quantity]
    big = max(bent, key=lambda r: abs(r.predicted))
    line = (f"sagitta of straight grid lines through k1 = {', '.join(f'{k:g}' for k in cfg.k1)}: e.g. {big.quantity.split(', ')[0].replace('sagitta of the ', '')} "
            f"at {big.quantity.split(', ')[1]} predicted {big.predicted:+.3f} px, measured {big.measured:+.3f} px; largest error "
            f"{max(abs(r.error) for r in bent):.3f} px; after cv2.undistort largest |sagitta| {max(abs(r.measured) for r in straight):.3f} px "
            f"(tolerance {TOLERANCE_PX:g} px)")
    return Outcome(rows, fig, line)


# ------------------------------------------------------------------ the figure
def _k1_text(k1: float) -> str:
    return "0" if k1 == 0 else f"{k1:+g}"


def _kind(k1: float) -> str:
    return "barrel" if k1 < 0 else "pincushion" if k1 > 0 else "no distortion"


def _draw_line_fit(ax, grid: np.ndarray, colour: str) -> None:
    """Corners of the top row and left column, and the chords through their ends."""
    for pts in (grid[0], grid[:, 0]):
        ax.plot(pts[:, 0], pts[:, 1], color=colour, lw=1.2, marker="o", ms=2.2)
        ax.plot(pts[[0, -1], 0], pts[[0, -1], 1], color="k", lw=0.9, ls=(0, (4, 2)))


def distortion_figure(ctx, settings, frames, photo_frames, results, rows):
    """Photographs and boards through barrel, none and pincushion; sagitta against k1; the board undistorted."""
    from dataclasses import replace

    shown = [k for k, s in enumerate(settings) if s.picture is not None]
    if not shown:
        ks = [s.k1 for s in settings]
        shown = sorted({int(np.argmin(ks)), int(np.argmin(np.abs(ks))), int(np.argmax(ks))})
    n = len(shown)
    has_photo = bool(photo_frames)
    fig = new_figure((13.33, 10.0 if has_photo else 7.5))
    gs = fig.add_gridspec(3 if has_photo else 2, 1, height_ratios=[1.0, 1.0, 1.05][: 3 if has_photo else 2])
    r0 = 0
    if has_photo:
        top = gs[0].subgridspec(1, n)
        for col, (k, pf) in enumerate(zip(shown, photo_frames)):
            ax = fig.add_subplot(top[0, col])
            show_picture(ax, pf.image, f"k1 = {_k1_text(settings[k].k1)}: {_kind(settings[k].k1)}", fontsize=10.5)
        r0 = 1
    mid = gs[r0].subgridspec(1, n)
    for col, k in enumerate(shown):
        ax = fig.add_subplot(mid[0, col])
        res = results[k]
        show_picture(ax, frames[k].image, f"sagitta of the top line: {res['sagitta']['top']:+.2f} px measured, "
                                          f"{res['sagitta_predicted']['top']:+.2f} px predicted", fontsize=9.5)
        _draw_line_fit(ax, res["found"], ACCENT[0])
    bottom = gs[r0 + 1].subgridspec(1, 2, width_ratios=[1.25, 1.0])
    ax = fig.add_subplot(bottom[0, 0])
    cam0 = settings[0].loaded.camera
    grid_w = _grid_world(ctx.loaded.scene.object(ctx.cfg.board))
    ks = np.array([s.k1 for s in settings])
    kk = np.linspace(ks.min(), ks.max(), 61)
    curves = {"top": [], "left": []}
    centre = (cam0.K[0, 2], cam0.K[1, 2])
    for k in kk:
        dist = cam0.dist.copy()
        dist[0] = k
        c = replace(cam0, dist=dist)
        g = c.project(grid_w.reshape(-1, 3)).reshape(grid_w.shape[0], grid_w.shape[1], 2)
        sg = line_sagittas(g, centre)
        for line in curves:
            curves[line].append(sg[line])
    for line, colour in (("top", ACCENT[0]), ("left", ACCENT[1])):
        ax.plot(kk, curves[line], color=colour, lw=1.5, label=f"{line} line: model (projected corners)")
        ax.plot(ks, [r["sagitta"][line] for r in results], ls="none", marker="o", ms=7, mfc="none", mew=2, color=colour,
                label=f"{line} line: measured (cv2.findChessboardCornersSB)")
        ax.plot(ks, [r["sagitta_undistorted"][line] for r in results], ls="none", marker="s", ms=5, color=colour, alpha=0.7,
                label=f"{line} line after cv2.undistort")
    ax.axhline(0.0, color="0.5", lw=0.8)
    ax.set_xlabel("k1 (OpenCV's first radial coefficient)")
    ax.set_ylabel("sagitta of the grid line (px, + = bows outwards)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="upper right")
    formula_box(ax, "x_d = x (1 + k1 r² + k2 r⁴ + k3 r⁶) + tangential\n"
                    "k1 < 0: barrel (lines bow outwards)\nk1 > 0: pincushion (inwards)\n"
                    f"tolerance ±{_tolerance(rows):g} px", loc="lower left", fontsize=9)
    # the most distorted board, undistorted
    k = int(np.argmax(np.abs(ks)))
    res = results[k]
    ax = fig.add_subplot(bottom[0, 1])
    su = res["sagitta_undistorted"]
    show_picture(ax, res["undistorted"], f"k1 = {_k1_text(ks[k])} after cv2.undistort(K, dist of the JSON):\n"
                                        f"sagitta top {su['top']:+.3f} px, left {su['left']:+.3f} px", fontsize=9.5)
    _draw_line_fit(ax, res["found_undistorted"], ACCENT[2])
    fig.suptitle("Radial distortion: the same straight lines through barrel and pincushion lenses", fontsize=14)
    return fig


def _tolerance(rows) -> float:  # the tolerance every row states (the same for all)
    return rows[0].tolerance
