"""``render demo dolly_zoom``: the Vertigo shot, measured.

The lecture: an object of height ``H`` at distance ``d`` images to
``f H / d``; moving the camera back along its axis while the focal length
grows as ``f(d) = f0 d / d0`` keeps the subject's image size, and
everything behind it grows: a background ``B`` further away is magnified,
relative to the start, by::

    M(d) = (f(d) / f0) (d0 + B) / (d + B) = d (d0 + B) / (d0 (d + B))

The demo renders a corridor (``scenes/demos/corridor.toml``) through the
config's pinhole camera, its focal length (``camera.focal_length_mm``) and
pose the start of the shot, moving it back along its axis until the
subject is ``[demo] end_distance_m`` away, in ``frames`` steps; the frames
make ``animation.gif``.

**What is measured.** Two one-row (or one-column) checkerboards with exact
edges: the subject (``[demo] subject``, a levelling staff of 0.1 m bands)
and the background (``[demo] background``, a ruler of 0.25 m squares on
the far wall). Every band edge is found on the pixels by the box-filter
area estimator (:func:`render.demo.measure.edge_position`, across the rows
or columns inside the target), and a straight line through the edges'
picture positions against their known positions on the target (metres)
gives each target's scale in pixels per metre: times the staff's length,
its image height; over the first frame's, the background's magnification.

**Predicted.** The subject: ``f(d) H / (d p)`` pixels (``p`` the pixel pitch),
the same in every frame; the background: ``M(d)`` above with ``d + B`` the
background's depth in each frame's camera.

**Tolerance.** The issue's: the subject's image height within 1 % of its
prediction (:data:`TOLERANCE_SUBJECT`; measured: within 0.003 %, its 9 band
edges are 13 to 20 px apart). The background's magnification within
0.5 % (:data:`TOLERANCE_BACKGROUND`): every ratio carries the first frame's
scale, fitted to the 6 edges of the far wall's ruler while it is smallest,
squares of 4 to 5 px and 2 or 3 rows of pixels inside its band at the
``--quick`` size; over five seeds that scale came within 0.24 % of
``fx / Z`` at ``--quick`` (480 px, 16 spp) and within 0.05 % at the
shipped size (720 px, 48 spp).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated

import numpy as np
from pydantic import Field

from .base import DemoCfg, Outcome, Row, find_object, raise_problems, render_all
from .measure import edge_position, edge_window, fit_line
from .plot import ACCENT, MEASURED_STYLE, PREDICTED_STYLE, formula_box, new_figure, show_picture

NAME = "dolly_zoom"
CONCEPT = "the dolly zoom: the camera backs away as the focal length grows, the subject keeps its size, the background grows"
#: relative tolerances: the subject's image height (the issue's 1 %), the background's magnification (module docstring)
TOLERANCE_SUBJECT = 0.01
TOLERANCE_BACKGROUND = 0.005
#: fewest edges measured on each target in every frame
MIN_EDGES = 5
#: whole pixels inside a target this far (px) from its sides are averaged into the profile
MARGIN_PX = 0.25


class Cfg(DemoCfg):
    """``[demo]`` of ``render demo dolly_zoom``."""

    #: the subject and the background: rectangles with a one-column (subject) or one-row (background) checkerboard
    subject: str = "staff"
    background: str = "far_ruler"
    #: camera-to-subject distance at the end of the shot (metres; the start is the config's pose)
    end_distance_m: float
    frames: Annotated[int, Field(ge=2, le=120)] = 24
    frame_ms: Annotated[int, Field(ge=20, le=10_000)] = 120
    #: width of the GIF's frames (pixels; the renders are scaled down to it, never up)
    gif_width: Annotated[int, Field(ge=16, le=4096)] = 360


@dataclass(frozen=True)
class Target:
    """A checkerboard band: its edges in the world and along it (metres)."""

    name: str
    instance_id: int
    along_m: np.ndarray       # position of each interior edge along the band
    points_w: np.ndarray      # (n, 3) the edges' centres
    across_w: np.ndarray      # (n, 2, 3) the ends of each edge across the band
    neighbours_w: np.ndarray  # (n, 2, 3) the edges (or band ends) before and after
    vertical_edges: bool      # the edges run up the picture (a row of squares) or across it (a column)
    length_m: float


@dataclass
class Frame:
    distance_m: float
    focal_length_mm: float
    loaded: object
    windows: dict             # target name -> list of (k, window, lines) measurable


def _target(scene, name, key, row: bool):
    obj, problem = find_object(scene, name, key)
    if problem:
        return None, problem
    tex = getattr(scene.material_of(obj), "color", None)
    if obj.shape != "rectangle" or getattr(tex, "type", None) != "checkerboard":
        return None, f"{key}: {name!r} must be a rectangle with a checkerboard colour (its bands)"
    w, h = obj.rectangle_size_m()
    sq = tex.square_m
    length, width = (w, h) if row else (h, w)
    n = length / sq
    if abs(n - round(n)) > 1e-6 or round(n) < 3 or width > sq * (1 + 1e-9):
        shape = "row" if row else "column"
        return None, (f"{key}: {name!r} must be one {shape} of whole {sq:g} m squares, at least 3 "
                      f"(got {length:g} x {width:g} m)")
    n = int(round(n))
    M, R = obj.to_world(), obj.rotation_matrix()

    def world(a, b):  # along, across (metres) -> world
        local = np.array([a, b, 0.0]) if row else np.array([b, a, 0.0])
        return M[:3, 3] + R @ local

    ts = np.array([-length / 2 + k * sq for k in range(n + 1)])
    inner = range(1, n)
    return Target(name, scene.instance_id(name), ts[1:-1],
                  np.array([world(ts[k], 0.0) for k in inner]),
                  np.array([[world(ts[k], -width / 2), world(ts[k], width / 2)] for k in inner]),
                  np.array([[world(ts[k - 1], 0.0), world(ts[k + 1], 0.0)] for k in inner]),
                  row, length), None


def _windows(cam, t: Target) -> list:
    """``(k, window, lines)`` of every edge of ``t`` measurable in this camera: the profile runs across the edges."""
    axis = 0 if t.vertical_edges else 1         # the picture coordinate that crosses the edges
    other = 1 - axis
    size = (cam.width, cam.height)
    out = []
    for k in range(len(t.points_w)):
        pts = np.concatenate([t.points_w[k:k + 1], t.across_w[k], t.neighbours_w[k]])
        if not np.all(cam.depth(pts) > 0):
            continue
        uv = cam.project(pts)
        lo, hi = sorted((uv[3, axis], uv[4, axis]))
        window = edge_window(uv[0, axis], lo, hi)
        if window is None or window[0] < 0 or window[1] > size[axis] - 1:
            continue
        a, b = sorted((uv[1, other], uv[2, other]))
        lines = [i for i in range(math.ceil(a + MARGIN_PX + 0.5), math.floor(b - MARGIN_PX - 0.5) + 1) if 0 <= i < size[other]]
        if lines:
            out.append((k, window, lines))
    return out


def prepare(ctx) -> tuple[list[Frame], tuple[Target, Target]]:
    cfg, loaded = ctx.cfg, ctx.loaded
    cam = loaded.camera
    problems = []
    if cam.model != "pinhole" or cam.intrinsics != "focal_length_mm":
        problems.append("camera.focal_length_mm: the dolly zoom changes a pinhole camera's focal length: give model = \"pinhole\", "
                        "focal_length_mm and sensor_width_mm")
    if cam.has_distortion:
        problems.append("camera.distortion: the dolly zoom needs an undistorted lens (all coefficients 0)")
    if loaded.scene is None:
        problems.append("scene.file: the dolly zoom needs a scene in our TOML format (its staff and ruler), not Mitsuba XML")
    raise_problems(problems, ctx)
    subject, bad_s = _target(loaded.scene, cfg.subject, "demo.subject", row=False)
    background, bad_b = _target(loaded.scene, cfg.background, "demo.background", row=True)
    raise_problems([p for p in (bad_s, bad_b) if p], ctx)
    fwd = cam.R[2]
    d0 = float(cam.depth(subject.points_w.mean(axis=0, keepdims=True))[0])
    if not d0 > 0:
        raise_problems([f"camera.position: the subject {cfg.subject!r} is behind the camera (depth {d0:.3g} m)"], ctx)
    d1 = cfg.end_distance_m
    f0 = cam.fx * cam.pixel_pitch_m * 1e3  # a pinhole: fx = f / pitch
    if not d1 > 0:
        raise_problems([f"demo.end_distance_m: the camera would reach or pass the subject ({d1:g} m from it): the focal length "
                        f"f0 d / d0 = {f0:g} mm x {d1:g} / {d0:.4g} = {f0 * d1 / d0:.4g} mm would not be positive"], ctx)
    if abs(d1 - d0) < 1e-6 * d0:
        raise_problems([f"demo.end_distance_m: must differ from the start, {d0:.4g} m (the subject's distance in the config's pose)"], ctx)
    C0 = cam.centre
    frames = []
    for d in np.linspace(d0, d1, cfg.frames):
        d = float(d)
        f_mm = f0 * d / d0
        C = C0 + (d0 - d) * fwd

        def move(raw, C=C):
            c = raw["camera"]
            if "position" in c:
                shift = np.asarray(c.get("look_at", C0 + fwd), float) - np.asarray(c["position"], float)
                c["position"], c["look_at"] = C.tolist(), (C + shift).tolist()
            else:
                c["t"] = (-(np.asarray(c["R"], float) @ C)).tolist()

        key = "demo.end_distance_m"
        lf = ctx.variant({"camera.focal_length_mm": f_mm}, edit=move,
                         keys={"camera.focal_length_mm": key, "camera.position": key, "camera.look_at": key, "camera.t": key})
        c = lf.camera
        windows = {t.name: _windows(c, t) for t in (subject, background)}
        for t in (subject, background):
            if len(windows[t.name]) < MIN_EDGES:
                problems.append(f"{key}: with the camera {d:.3g} m from the subject (f = {f_mm:.4g} mm) only {len(windows[t.name])} edges "
                                f"of {t.name!r} can be measured (at least {MIN_EDGES}): it is out of view, hidden, or its bands are "
                                "too narrow in the picture")
        frames.append(Frame(d, f_mm, lf, windows))
        if problems:
            break
    raise_problems(problems, ctx)
    return frames, (subject, background)


def target_scale(cam_frame: Frame, t: Target, radiance: np.ndarray, ids: np.ndarray) -> tuple[float, int]:
    """Pixels per metre along a target, fitted to its measured edges; and the number of edges used."""
    luma = np.asarray(radiance, np.float64).sum(axis=2)
    pos, along = [], []
    for k, window, lines in cam_frame.windows[t.name]:
        first, last = window[0], window[1]
        span = range(first, last + 1)
        block = luma[np.ix_(lines, span)] if t.vertical_edges else luma[np.ix_(span, lines)].T
        idb = ids[np.ix_(lines, span)] if t.vertical_edges else ids[np.ix_(span, lines)].T
        if not np.all(idb == t.instance_id):
            continue
        profile = np.zeros(last + 1)
        profile[first:] = block.mean(axis=0)
        p = edge_position(profile, window)
        if math.isfinite(p):
            pos.append(p)
            along.append(t.along_m[k])
    if len(pos) < 2:
        return float("nan"), len(pos)
    a, _, _ = fit_line(along, pos)
    return abs(a), len(pos)


def run(ctx, plan, progress=None) -> Outcome:
    frames, (subject, background) = plan
    rendered = render_all([f.loaded for f in frames], progress)
    cam0 = frames[0].loaded.camera
    pitch = cam0.pixel_pitch_m
    z_bg0 = float(cam0.depth(background.points_w.mean(axis=0, keepdims=True))[0])
    results, problems = [], []
    for f, r in zip(frames, rendered):
        s_px_m, n_s = target_scale(f, subject, r.radiance, r.ground_truth["id"])
        b_px_m, n_b = target_scale(f, background, r.radiance, r.ground_truth["id"])
        for t, n in ((subject, n_s), (background, n_b)):
            if n < MIN_EDGES and not problems:
                problems.append(f"demo.end_distance_m: with the camera {f.distance_m:.3g} m from the subject only {n} edges of "
                                f"{t.name!r} show in the rendered picture (at least {MIN_EDGES}): something stands in front of it")
        z_bg = float(f.loaded.camera.depth(background.points_w.mean(axis=0, keepdims=True))[0])
        results.append({"subject_px": s_px_m * subject.length_m, "background_px_per_m": b_px_m, "edges": (n_s, n_b),
                        "predicted_subject_px": f.focal_length_mm * 1e-3 / pitch * subject.length_m / f.distance_m,
                        "predicted_magnification": (f.focal_length_mm / frames[0].focal_length_mm) * z_bg0 / z_bg,
                        "background_depth_m": z_bg})
    raise_problems(problems, ctx)  # nothing is written: the demonstration is impossible from there
    b0 = results[0]["background_px_per_m"]
    rows = []
    for f, m in zip(frames, results):
        m["magnification"] = m["background_px_per_m"] / b0
        setting = f"camera {f.distance_m:.3f} m from the subject, f = {f.focal_length_mm:.2f} mm"
        rows.append(Row(f"subject image height, {setting}", m["predicted_subject_px"], m["subject_px"], "px",
                        TOLERANCE_SUBJECT * m["predicted_subject_px"]))
        rows.append(Row(f"background magnification, {setting}", m["predicted_magnification"], m["magnification"], "x",
                        TOLERANCE_BACKGROUND * m["predicted_magnification"]))
    fig = dolly_figure(ctx, frames, rendered, results, rows)
    captions = [f"d = {f.distance_m:.2f} m  f = {f.focal_length_mm:.0f} mm  staff {m['subject_px']:.1f} px  background x{m['magnification']:.2f}"
                for f, m in zip(frames, results)]
    subj = [m["subject_px"] for m in results]
    spread = (max(subj) - min(subj)) / float(np.mean(subj))
    worst_s = max(abs(r.error) / r.predicted for r in rows[0::2])
    worst_b = max(abs(r.error) / r.predicted for r in rows[1::2])
    last = results[-1]
    line = (f"f(d) = f0 d / d0 from {frames[0].focal_length_mm:.3g} to {frames[-1].focal_length_mm:.3g} mm over {len(frames)} frames: "
            f"subject image height predicted {results[0]['predicted_subject_px']:.2f} px in every frame, measured within {worst_s:.3%} "
            f"(spread {spread:.3%}; tolerance {TOLERANCE_SUBJECT:.0%}); background magnification at the end predicted "
            f"{last['predicted_magnification']:.4f}, measured {last['magnification']:.4f}, largest error {worst_b:.3%} "
            f"(tolerance {TOLERANCE_BACKGROUND:.1%})")
    pictures = [_scaled(r.image, ctx.cfg.gif_width) for r in rendered]
    return Outcome(rows, fig, line, animation=(pictures, captions, ctx.cfg.frame_ms))


def _scaled(picture: np.ndarray, width: int) -> np.ndarray:
    """``picture`` (H, W, 3) uint8 scaled down to ``width`` pixels across (Lanczos), or as it is when narrower."""
    from PIL import Image

    h, w = picture.shape[:2]
    if w <= width:
        return picture
    return np.asarray(Image.fromarray(picture).resize((width, max(1, round(h * width / w))), Image.LANCZOS))


# ------------------------------------------------------------------ the figure
def dolly_figure(ctx, frames, rendered, results, rows):
    """The first, middle and last frames; the subject's height and the background's magnification against the distance."""
    fig = new_figure((13.33, 8.0))
    gs = fig.add_gridspec(2, 1, height_ratios=[1.0, 1.05])
    top = gs[0].subgridspec(1, 3)
    picks = sorted({0, len(frames) // 2, len(frames) - 1})
    for col, k in enumerate(picks):
        ax = fig.add_subplot(top[0, col])
        f, m = frames[k], results[k]
        show_picture(ax, rendered[k].image, f"camera {f.distance_m:.2f} m from the staff, f = {f.focal_length_mm:.1f} mm\n"
                                            f"staff {m['subject_px']:.1f} px tall, background ×{m['magnification']:.3f}", fontsize=10)
    bottom = gs[1].subgridspec(1, 2)
    d = np.array([f.distance_m for f in frames])
    dd = np.linspace(d.min(), d.max(), 200)
    ax = fig.add_subplot(bottom[0, 0])
    pred = results[0]["predicted_subject_px"]
    ax.axhspan(pred * (1 - TOLERANCE_SUBJECT), pred * (1 + TOLERANCE_SUBJECT), color="0.88", lw=0, label=f"±{TOLERANCE_SUBJECT:.0%}")
    ax.plot(dd, np.full_like(dd, pred), **PREDICTED_STYLE, label="predicted: f(d) H / (d p), constant")
    ax.plot(d, [m["subject_px"] for m in results], **MEASURED_STYLE, label="measured: the staff's band edges")
    ax.set_xlabel("camera to subject distance d (m)")
    ax.set_ylabel("subject image height (px)")
    ax.set_ylim(pred * (1 - 3 * TOLERANCE_SUBJECT), pred * (1 + 3 * TOLERANCE_SUBJECT))
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8.5, loc="lower right")
    ax.set_title("the subject keeps its size", fontsize=10.5)
    ax = fig.add_subplot(bottom[0, 1])
    d0 = frames[0].distance_m
    B = results[0]["background_depth_m"] - d0
    ax.plot(dd, dd * (d0 + B) / (d0 * (dd + B)), **PREDICTED_STYLE, label="predicted M(d)")
    ax.plot(d, [m["magnification"] for m in results], **{**MEASURED_STYLE, "color": ACCENT[1]}, label="measured: the far wall's ruler")
    ax.set_xlabel("camera to subject distance d (m)")
    ax.set_ylabel("background magnification (× the first frame)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8.5, loc="lower right")
    ax.set_title("the background grows", fontsize=10.5)
    formula_box(ax, f"f(d) = f0 d / d0: image f H / d stays\nM(d) = d (d0 + B) / (d0 (d + B))\n"
                    f"d0 = {d0:.2f} m, B = {B:.2f} m behind the subject", loc="upper left", fontsize=9.5)
    fig.suptitle("The dolly zoom: the camera backs away while the focal length grows", fontsize=14)
    return fig
