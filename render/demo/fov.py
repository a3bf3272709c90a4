"""``render demo fov``: the field of view of one sensor behind three focal lengths.

The lecture's formula: a lens of focal length ``f`` in front of a sensor
``w`` wide sees a horizontal angle ``FOV = 2 atan(w / 2f)``. The demo
stands a pinhole camera in a living room (``scenes/demo_room.toml``) and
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
from pydantic import AfterValidator, Field

from ..validation import PositiveFloat
from .base import DemoCfg, Outcome, Row, raise_problems, render_all
from .measure import edge_position, edge_window, fit_line

NAME = "fov"
CONCEPT = "field of view from focal length and sensor size"
#: |measured - predicted| field of view accepted (degrees; module docstring)
TOLERANCE_DEG = 0.01
#: fewest measurable ruler edges per picture, and the share of the picture's width they must span
MIN_EDGES = 6
MIN_SPAN = 0.4
#: rows of the band used: whole pixels inside it, this far (px) from its top and bottom edges
ROW_MARGIN_PX = 0.25


def _distinct(values):
    if len(set(values)) != len(values):
        raise ValueError(f"must not repeat a value (got {values})")
    return values


class Cfg(DemoCfg):
    """``[demo]`` of ``render demo fov``."""

    #: one picture per focal length, on the config's sensor
    focal_lengths_mm: Annotated[list[PositiveFloat], Field(min_length=1, max_length=6), AfterValidator(_distinct)] = [24.0, 50.0, 200.0]
    #: scene objects that are rulers: rectangles with a one-row checkerboard texture
    rulers: Annotated[list[str], Field(min_length=1), AfterValidator(_distinct)] = ["ruler_back", "ruler_left", "ruler_right"]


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
    try:
        obj = scene.object(name)
    except KeyError:
        return [], [f"{key}: no object named {name!r} in the scene"]
    mat = scene.material_of(obj)
    tex = getattr(mat, "color", None)
    if obj.shape != "rectangle" or getattr(tex, "type", None) != "checkerboard":
        return [], [f"{key}: {name!r} must be a rectangle with a checkerboard colour (the ruler's squares)"]
    s = obj.scale_vector()
    w, h = obj.size[0] * s[0], obj.size[1] * s[1]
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
    dict
        ``fx``, ``cx`` (pixels), ``fov_deg``, ``rms_px`` (residual of the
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
    fx, cx, rms = fit_line(tans, us)
    W = pic.loaded.camera.width
    fov = math.degrees(math.atan((cx + 0.5) / fx) + math.atan((W - 0.5 - cx) / fx))
    return {"fx": fx, "cx": cx, "fov_deg": fov, "rms_px": rms, "u": np.array(us), "tan": np.array(tans), "rows": np.array(rows_used), "below": np.array(below)}


def run(ctx, pictures: list[Picture], progress=None) -> Outcome:
    frames = render_all([p.loaded for p in pictures], progress)
    fits = [measure_picture(p, f.radiance, f.ground_truth["id"]) for p, f in zip(pictures, frames)]
    rows = [Row(f"horizontal field of view, {p.focal_length_mm:g} mm", p.predicted_deg, m["fov_deg"], "deg", TOLERANCE_DEG)
            for p, m in zip(pictures, fits)]
    from .figures import fov_figure

    fig = fov_figure(ctx, pictures, frames, fits, rows)
    w_mm = pictures[0].loaded.camera.pixel_pitch_m * pictures[0].loaded.camera.width * 1e3
    parts = ", ".join(f"{p.focal_length_mm:g} mm {r.predicted:.3f} vs {r.measured:.3f} deg" for p, r in zip(pictures, rows))
    worst = max(abs(r.error) for r in rows)
    line = (f"2 atan(w / 2f) on a {w_mm:g} mm sensor, predicted vs measured: {parts}; "
            f"largest error {worst:.4f} deg (tolerance {TOLERANCE_DEG:g} deg)")
    return Outcome(rows, fig, line)
