"""``render demo fov``: the field of view of one sensor behind three focal lengths.

The lecture's formula: a lens of focal length ``f`` in front of a sensor
``w`` wide sees a horizontal angle ``FOV = 2 atan(w / 2f)``. The demo
stands a pinhole camera in a living room (``scenes/demos/living_room.toml``) and
renders it at each of ``[demo] focal_lengths_mm`` on the config's sensor
(``camera.sensor_width_mm``).

**What is measured.** A ruler runs around the room at eye level: one row
of black and white squares of known size (Mitsuba's procedural
checkerboard, whose edges are exact). Every square edge is a known world
point; in the picture it is a vertical step between two flat levels, whose
sub-pixel column the box-filter area estimator finds
(:func:`render.demo.measure.edge_position`, exact for any phase). The
camera's pose is the configured one, so each edge's horizontal angle is
known, ``tan(alpha) = x_c / z_c``; a straight-line fit of the measured
columns against ``tan(alpha)`` gives the picture's angular scale ``fx`` and
centre ``cx`` (pixels), and the angle between the outer edges of the first
and last pixel columns is the measured field of view::

    FOV = atan((cx + 1/2) / fx) + atan((W - 1/2 - cx) / fx)

Only the pixels enter: the fit never sees the configured intrinsics (the
model only says where to look for each edge, within a quarter pixel).

**Tolerance** (:data:`TOLERANCE_DEG`). The estimator is exact for a
box-filtered step between two levels that change linearly across the
window (each plateau's level is a straight line through its pixels), so
what remains is Monte Carlo noise: each edge pixel's coverage is estimated
from its samples, and the renderer picks one of the room's point lights per
sample. Measured on the shipped config: edges land within 0.06 px rms of
the model at the ``--quick`` 8 spp and 480 px (0.011 px at 64 spp and
960 px), which puts the field of view within 0.0015 degrees (0.0002). The
tolerance, 0.01 degrees, is about six times the worst of these.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated

import numpy as np
from pydantic import Field

from ..validation import Distinct, PositiveFloat
from .base import DemoCfg, Outcome, Row, find_object, raise_problems, render_all
from .measure import edge_position, edge_window, fit_line
from .plot import ACCENT, MEASURED_STYLE, PREDICTED_STYLE, footprints, formula_box, new_figure, plan_view, ray_reach, show_picture

NAME = "fov"
CONCEPT = "field of view from focal length and sensor size"
#: |measured - predicted| field of view accepted (degrees; module docstring)
TOLERANCE_DEG = 0.01
#: fewest measurable ruler edges per picture, and the share of the picture's width they must span
MIN_EDGES = 6
MIN_SPAN = 0.4
#: rows of the band used: whole pixels inside it, this far (px) from its top and bottom edges
ROW_MARGIN_PX = 0.25


class Cfg(DemoCfg):
    """``[demo]`` of ``render demo fov``."""

    #: one picture per focal length, on the config's sensor
    focal_lengths_mm: Annotated[list[PositiveFloat], Field(min_length=1, max_length=6), Distinct] = [24.0, 50.0, 200.0]
    #: scene objects that are rulers: rectangles with a one-row checkerboard texture
    rulers: Annotated[list[str], Field(min_length=1), Distinct] = ["ruler_back", "ruler_left", "ruler_right"]


@dataclass(frozen=True)
class Edge:
    """One square edge of a ruler: where it is in the world and where the model puts it."""

    ruler: str
    instance_id: int
    point_w: np.ndarray       # on the band's centre line
    top_w: np.ndarray         # top and bottom of the edge
    bottom_w: np.ndarray
    before_w: np.ndarray      # the neighbouring edges (or the ruler's ends)
    after_w: np.ndarray


@dataclass
class Picture:
    """One focal length: its config and the edges that can be measured in it."""

    focal_length_mm: float
    loaded: object
    edges: list            # (Edge, window, rows, tan_alpha)
    predicted_deg: float


def _ruler_edges(scene, name: str, key: str) -> tuple[list, list]:
    """``(edges, problems)`` of one ruler object."""
    obj, problem = find_object(scene, name, key)
    if problem:
        return [], [problem]
    mat = scene.material_of(obj)
    tex = getattr(mat, "color", None)
    if obj.shape != "rectangle" or getattr(tex, "type", None) != "checkerboard":
        return [], [f"{key}: {name!r} must be a rectangle with a checkerboard colour (the ruler's squares)"]
    w, h = obj.rectangle_size_m()
    sq = tex.square_m
    n = w / sq
    if abs(n - round(n)) > 1e-6 or round(n) < 2:
        return [], [f"{key}: {name!r} must be a whole number (>= 2) of {sq:g} m squares long (got {w:g} m)"]
    if h > sq * (1 + 1e-9):
        return [], [f"{key}: {name!r} must be one row of squares: at most {sq:g} m high (got {h:g} m)"]
    n = int(round(n))
    M = obj.to_world()
    R = obj.rotation_matrix()

    def world(x, y=0.0):  # local metres (the rectangle centred at its origin) -> world
        return M[:3, 3] + R @ np.array([x, y, 0.0])

    xs = [-w / 2 + k * sq for k in range(n + 1)]
    iid = scene.instance_id(name)
    edges = [Edge(name, iid, world(xs[k]), world(xs[k], h / 2), world(xs[k], -h / 2), world(xs[k - 1]), world(xs[k + 1]))
             for k in range(1, n)]
    return edges, []


def _measurable(cam, edge: Edge):
    """``(window, rows, tan_alpha)`` of an edge in this camera's picture, or ``None``."""
    pts = np.stack([edge.point_w, edge.top_w, edge.bottom_w, edge.before_w, edge.after_w])
    pc = (cam.R @ pts.T).T + cam.t
    if not np.all(pc[:, 2] > 0):
        return None
    uv = cam.project(pts)
    u, v = uv[0]
    lo, hi = sorted((uv[3, 0], uv[4, 0]))
    window = edge_window(u, lo, hi)
    if window is None or window[0] < 0 or window[1] > cam.width - 1:
        return None
    top, bottom = sorted((uv[1, 1], uv[2, 1]))
    rows = list(range(math.ceil(top + ROW_MARGIN_PX + 0.5), math.floor(bottom - ROW_MARGIN_PX - 0.5) + 1))
    rows = [r for r in rows if 0 <= r < cam.height]
    if not rows:
        return None
    return window, rows, float(pc[0, 0] / pc[0, 2])


def _square_px(cam, edges: list) -> float:
    """Median width (pixels) of the ruler squares in front of the camera, as the model draws them."""
    widths = []
    for e in edges:
        pts = np.stack([e.before_w, e.point_w])
        if np.all(cam.depth(pts) > 0):
            uv = cam.project(pts)
            widths.append(abs(uv[1, 0] - uv[0, 0]))
    return float(np.median(widths)) if widths else float("nan")


def predicted_fov_deg(sensor_width_m: float, focal_length_m: float) -> float:
    """The lecture's ``2 atan(w / 2f)`` in degrees."""
    return math.degrees(2.0 * math.atan(sensor_width_m / (2.0 * focal_length_m)))


def prepare(ctx) -> list[Picture]:
    """Check the config and find the measurable edges of every picture (nothing rendered)."""
    cfg, loaded = ctx.cfg, ctx.loaded
    cam = loaded.camera
    problems = []
    if cam.model != "pinhole":
        problems.append(f"camera.model: the fov demo uses a pinhole camera, whose picture is the lecture's projection (got {cam.model!r})")
    if cam.intrinsics != "focal_length_mm":
        problems.append("camera.focal_length_mm: the fov demo needs the intrinsics from focal_length_mm and sensor_width_mm (a physical sensor)")
    if cam.has_distortion:
        problems.append("camera.distortion: the fov demo needs an undistorted lens (all coefficients 0)")
    if abs(cam.R[2, 1]) > 1e-9 or abs(cam.R[0, 1]) > 1e-9:
        problems.append("camera.look_at: the fov demo needs a level camera (horizontal optical axis, no roll): the ruler's edges are then vertical in the picture")
    if loaded.scene is None:
        problems.append("scene.file: the fov demo needs a scene in our TOML format (its rulers), not Mitsuba XML")
    raise_problems(problems, ctx)
    edges = []
    for i, name in enumerate(cfg.rulers):
        found, bad = _ruler_edges(loaded.scene, name, f"demo.rulers[{i}]")
        edges.extend(found)
        problems.extend(bad)
    raise_problems(problems, ctx)
    pictures = []
    for i, f_mm in enumerate(cfg.focal_lengths_mm):
        key = f"demo.focal_lengths_mm[{i}]"
        lf = ctx.variant({"camera.focal_length_mm": f_mm}, keys={"camera.focal_length_mm": key})
        c = lf.camera
        usable = []
        for e in edges:
            m = _measurable(c, e)
            if m is not None:
                usable.append((e, *m))
        span = (max(w[0][1] for _, *w in usable) - min(w[0][0] for _, *w in usable)) / c.width if usable else 0.0
        if len(usable) < MIN_EDGES or span < MIN_SPAN:
            sq = _square_px(c, edges)
            if sq > c.width / MIN_EDGES:
                why = f"its squares are {sq:.0f} px wide at this focal length, too few fit across the {c.width} px picture"
            elif sq < 2.5:
                why = f"its squares are only {sq:.1f} px wide at this focal length and camera.width (an edge needs >= 2.5 px either side)"
            else:
                why = "the ruler is out of view or hidden"
            problems.append(f"{key}: at {f_mm:g} mm only {len(usable)} ruler edges can be measured, spanning {span:.0%} of the picture "
                            f"(at least {MIN_EDGES}, spanning {MIN_SPAN:.0%}): {why}")
            continue
        pictures.append(Picture(f_mm, lf, usable, predicted_fov_deg(c.pixel_pitch_m * c.width, f_mm * 1e-3)))
    raise_problems(problems, ctx)
    return pictures


def measure_picture(pic: Picture, radiance: np.ndarray, ids: np.ndarray) -> dict:
    """Fit ``u = fx tan(alpha) + cx`` to the measured edges of one picture.

    Returns
    -------
    dict or None
        ``None`` when fewer than :data:`MIN_EDGES` edges show (something
        stands in front of the ruler); else ``fx``, ``cx`` (pixels), ``fov_deg``, ``rms_px`` (residual of the
        fit), ``u`` and ``tan`` (the edges used), ``rows`` (the mean band row
        of each) and ``below`` (a row just under the band, for markers).
    """
    luma = np.asarray(radiance, np.float64).sum(axis=2)
    us, tans, rows_used, below = [], [], [], []
    for edge, window, rows, tan in pic.edges:
        first, last = window[0], window[1]
        if not np.all(ids[np.ix_(rows, range(first, last + 1))] == edge.instance_id):
            continue  # something stands in front of the ruler here
        u = edge_position(luma[rows].mean(axis=0), window)
        if math.isfinite(u):
            us.append(u)
            tans.append(tan)
            rows_used.append(float(np.mean(rows)))
            below.append(float(max(rows)) + 3.0)
    if len(us) < MIN_EDGES:
        return None
    fx, cx, rms = fit_line(tans, us)
    W = pic.loaded.camera.width
    fov = math.degrees(math.atan((cx + 0.5) / fx) + math.atan((W - 0.5 - cx) / fx))
    return {"fx": fx, "cx": cx, "fov_deg": fov, "rms_px": rms, "u": np.array(us), "tan": np.array(tans), "rows": np.array(rows_used), "below": np.array(below)}


def run(ctx, pictures: list[Picture], progress=None) -> Outcome:
    frames = render_all([p.loaded for p in pictures], progress)
    fits = [measure_picture(p, f.radiance, f.ground_truth["id"]) for p, f in zip(pictures, frames)]
    i_of = {f: i for i, f in enumerate(ctx.cfg.focal_lengths_mm)}
    raise_problems([f"demo.focal_lengths_mm[{i_of[p.focal_length_mm]}]: at {p.focal_length_mm:g} mm fewer than {MIN_EDGES} ruler edges "
                    "show in the rendered picture: something stands in front of the ruler" for p, m in zip(pictures, fits) if m is None], ctx)
    rows = [Row(f"horizontal field of view, {p.focal_length_mm:g} mm", p.predicted_deg, m["fov_deg"], "deg", TOLERANCE_DEG)
            for p, m in zip(pictures, fits)]
    fig = fov_figure(ctx, pictures, frames, fits, rows)
    w_mm = pictures[0].loaded.camera.pixel_pitch_m * pictures[0].loaded.camera.width * 1e3
    parts = ", ".join(f"{p.focal_length_mm:g} mm {r.predicted:.3f} vs {r.measured:.3f} deg" for p, r in zip(pictures, rows))
    worst = max(abs(r.error) for r in rows)
    line = (f"2 atan(w / 2f) on a {w_mm:g} mm sensor, predicted vs measured: {parts}; "
            f"largest error {worst:.4f} deg (tolerance {TOLERANCE_DEG:g} deg)")
    return Outcome(rows, fig, line)


# ------------------------------------------------------------------ the figure
def fov_figure(ctx, pictures, frames, fits, rows):
    """Pictures at each focal length; the view cones over the floor plan; FOV against f."""
    from matplotlib.patches import Rectangle

    n = len(pictures)
    fig = new_figure()
    gs = fig.add_gridspec(2, 1, height_ratios=[1.0, 1.15])
    top = gs[0].subgridspec(1, n)
    bottom = gs[1].subgridspec(1, 2, width_ratios=[1.0, 1.35])
    order = sorted(range(n), key=lambda k: pictures[k].focal_length_mm)
    widest = order[0]
    for k in range(n):
        p, fr, m, r = pictures[k], frames[k], fits[k], rows[k]
        ax = fig.add_subplot(top[0, k])
        show_picture(ax, fr.image, f"f = {p.focal_length_mm:g} mm: {r.measured:.3f}° measured\n(2 atan(w/2f) = {r.predicted:.3f}°)", fontsize=10)
        ax.plot(m["u"], m["below"], ls="none", marker="^", ms=3.5, mew=0, color="#00c8ff")
        if k == widest:
            cam_w = p.loaded.camera
            for j in order[1:]:
                cj, mj = pictures[j].loaded.camera, fits[j]
                s = m["fx"] / mj["fx"]
                u0, u1 = m["cx"] + s * (-0.5 - mj["cx"]), m["cx"] + s * (cj.width - 0.5 - mj["cx"])
                cy_w, cy_j = cam_w.K[1, 2], cj.K[1, 2]
                v0, v1 = cy_w + s * (-0.5 - cy_j), cy_w + s * (cj.height - 0.5 - cy_j)
                colour = ACCENT[j % len(ACCENT)]
                ax.add_patch(Rectangle((u0, v0), u1 - u0, v1 - v0, fill=False, ec=colour, lw=1.8))
                ax.text(u0 + 3, v0 + 3, f"{pictures[j].focal_length_mm:g} mm", color=colour, fontsize=8.5, va="top", ha="left",
                        bbox={"fc": "white", "ec": "none", "alpha": 0.8, "pad": 1.0})
        for spine in ax.spines.values():
            spine.set_edgecolor(ACCENT[k % len(ACCENT)])
            spine.set_linewidth(2.5)

    # the view cones over the floor plan
    ax = fig.add_subplot(bottom[0, 0])
    scene = ctx.loaded.scene
    plan_view(ax, scene)
    cam = pictures[0].loaded.camera
    c = cam.centre
    fwd = cam.R[2]
    heading = math.atan2(fwd[0], fwd[2])
    walls = [data for kind, data, _ in footprints(scene) if kind == "line"]
    for k in range(n):
        half = math.radians(rows[k].measured) / 2.0
        colour = ACCENT[k % len(ACCENT)]
        pts = [(c[0], c[2])]
        for a in np.linspace(heading - half, heading + half, 64):
            d = np.array([math.sin(a), math.cos(a)])
            pts.append(tuple(np.array([c[0], c[2]]) + ray_reach(np.array([c[0], c[2]]), d, walls) * d))
        xs, zs = zip(*pts)
        ax.fill(xs, zs, color=colour, alpha=0.12, lw=0)
        ax.plot([xs[1], xs[0], xs[-1]], [zs[1], zs[0], zs[-1]], color=colour, lw=1.6, label=f"{pictures[k].focal_length_mm:g} mm: {rows[k].measured:.2f}°")
    ax.plot([c[0]], [c[2]], marker="^", color="k", ms=9)
    ax.annotate("camera", (c[0], c[2]), xytext=(8, -4), textcoords="offset points", fontsize=9)
    xs_all = [e[0].point_w[0] for e in pictures[0].edges] + [c[0]]
    ax.set_xlim(min(xs_all) - 0.6, max(xs_all) + 0.6)
    ax.set_ylim(c[2] + 0.6, min(e[0].point_w[2] for e in pictures[0].edges) - 0.6)
    ax.legend(loc="lower right", fontsize=8.5, framealpha=0.9)
    ax.set_title("plan view: the same camera, the measured fields of view\n(dotted: the ruler at eye level)", fontsize=10)

    # FOV against focal length
    ax = fig.add_subplot(bottom[0, 1])
    w_m = cam.pixel_pitch_m * cam.width
    fs = np.array([p.focal_length_mm for p in pictures])
    f = np.geomspace(fs.min() / 2.0, fs.max() * 2.0, 300)
    ax.plot(f, np.degrees(2 * np.arctan(w_m * 1e3 / (2 * f))), **PREDICTED_STYLE, label="predicted: 2 atan(w / 2f)")
    ax.plot(fs, [r.measured for r in rows], **MEASURED_STYLE, label="measured on the renders (ruler edges)")
    for p, r in zip(pictures, rows):
        ax.annotate(f"{r.measured:.3f}° (error {r.error:+.4f}°)", (p.focal_length_mm, r.measured), xytext=(10, 6),
                    textcoords="offset points", fontsize=9)
    ax.set_xscale("log")
    ax.set_xticks(fs, [f"{v:g}" for v in fs])
    ax.set_xticks([], minor=True)
    ax.set_xlabel("focal length f (mm)")
    ax.set_ylabel("horizontal field of view (degrees)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="lower left", fontsize=9)
    formula_box(ax, f"FOV = 2 atan(w / 2f)\nw = {w_m * 1e3:g} mm sensor width\n"
                    "measured: fit u = fx tan(α) + cx to the\nruler edges, FOV = angle across the picture\n"
                    f"tolerance ±{rows[0].tolerance:g}°", loc="upper right", fontsize=9.5)
    fig.suptitle(f"Field of view: one {w_m * 1e3:g} mm sensor behind {', '.join(f'{v:g}' for v in fs)} mm lenses", fontsize=14)
    return fig
