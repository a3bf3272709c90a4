"""``render demo orthographic``: perspective against orthographic projection of parallel lines.

The lecture: a perspective camera maps ``(x, y, z)`` to ``(f x / z, f y / z)``,
so parallel lines that recede meet in the picture at their vanishing point
``K R d`` (``d`` their direction); an orthographic camera maps ``(x, y, z)``
to ``(x, y) / m`` (``m`` metres per pixel), so they stay parallel and
distant things are not smaller. The demo renders a country road
(``scenes/demos/country_road.toml``) through the config's pinhole camera and through
an orthographic camera looking the same way (``[demo] orthographic_width_m``
across;
moved back along its axis by ``orthographic_backoff_m``, which an
orthographic picture does not see, so that no ray starts under the
ground).

**What is measured.** The road's two solid edge lines (``[demo] lines``) are
parallel in the world. In every picture row that crosses a line between
clear asphalt, the line's centre is the centroid of its light above the
asphalt (:func:`render.demo.measure.stripe_centre`; the asphalt's level is a
straight line fitted to the pixels either side). A box-filtered stripe's
centroid depends on its sub-pixel phase by at most ``1/8w`` px (``w`` its
width), zero on average: along a slanting line the phase turns over every
few rows and the fit averages it away; an upright line keeps one phase,
which moves it sideways without turning it. A straight line ``u = a v + b`` fitted through
the centres of each edge line gives its direction in the picture; the
measured convergence is the angle between the two fitted lines (positive
when they close towards the top of the picture), and in perspective their
intersection is the measured vanishing point. The model says only where to
look (which columns are the line and which are asphalt, with 0.25 px to
spare); the ground-truth ids only skip rows where something would stand in
front of a line.

**Predicted.** Perspective: the angle between the two lines projected by the
camera model (the pinhole ``K [R | t]``) and the vanishing point ``K R d``.
Orthographic: 0 (and no vanishing point).

**Tolerance.** Each row's centre carries the stripe's phase error and the
Monte Carlo noise of the sky's light and the antialiasing: the fitted lines'
residuals are 0.06 px rms in perspective and 0.03 px orthographic at the
``--quick`` size (480 px, 16 spp), 0.03 px at the shipped size. Fitted over
250 to 640 rows, a line's direction is good to about 0.002 degrees; the
errors measured on the shipped config are at most 0.0012 degrees for the
angle between the lines and 0.013 px for the vanishing point, which lies a
few dozen rows beyond the last measured one. The tolerances
(:data:`TOLERANCE_DEG`, 0.02 degrees; :data:`TOLERANCE_VP_PX`, 1 px) leave
room for configs that put the lines or the vanishing point further out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated

import numpy as np
from pydantic import Field

from ..validation import Distinct, PositiveFloat
from .base import DemoCfg, Outcome, Row, find_object, raise_problems, render_all
from .measure import fit_line, stripe_centre
from .plot import ACCENT, PREDICTED_STYLE, new_figure, show_picture

NAME = "orthographic"
CONCEPT = "perspective against orthographic projection: parallel lines converge or stay parallel"
#: |measured - predicted| angle between the lines (degrees) and vanishing point (pixels) accepted
TOLERANCE_DEG = 0.02
TOLERANCE_VP_PX = 1.0
#: fewest measured rows per line, and the share of the picture's height they must span
MIN_ROWS = 20
MIN_SPAN = 0.25
#: margin (pixels) between the stripe the model predicts and the asphalt taken as background
MARGIN_PX = 0.25
#: a line steeper than this in the picture (|du/dv|) cannot be measured row by row
MAX_SLOPE = 1.5


class Cfg(DemoCfg):
    """``[demo]`` of ``render demo orthographic``."""

    #: the width of the orthographic picture on the objects (metres): its scale is this over camera.width
    orthographic_width_m: PositiveFloat
    #: the orthographic camera stands this far behind the perspective one, on the same axis
    orthographic_backoff_m: Annotated[float, Field(ge=0)] = 100.0
    #: two rectangles of the scene that are parallel lines (the measurement targets)
    lines: Annotated[list[str], Field(min_length=2, max_length=2), Distinct] = ["edge_line_left", "edge_line_right"]
    #: flat ground either side of each line (metres) taken as its background
    clear_m: PositiveFloat = 0.8


@dataclass(frozen=True)
class Line:
    """A painted line: its centre line and its half width in the world."""

    name: str
    instance_id: int
    a_w: np.ndarray     # one end of the centre line
    b_w: np.ndarray     # the other end
    across_w: np.ndarray  # unit vector across the line, in its plane
    half_width_m: float


@dataclass
class View:
    """One projection: its config and, per line, the rows to measure."""

    label: str
    loaded: object
    rows: list          # per line: list of (v, first, last, inner_first, inner_last)
    predicted_lines: list  # per line: (u0, v0, du/dv, (v_min, v_max)) of its projected centre line
    vanishing_point: np.ndarray | None

    @property
    def predicted_slopes(self) -> list:
        return [p[2] for p in self.predicted_lines]


def _line(scene, name, key):
    obj, problem = find_object(scene, name, key)
    if problem:
        return None, problem
    if obj.shape != "rectangle":
        return None, f"{key}: {name!r} must be a rectangle (a painted line)"
    w, h = obj.rectangle_size_m()
    R, t = obj.rotation_matrix(), np.asarray(obj.position, float)
    along, across, length, half = (R[:, 1], R[:, 0], h, w / 2) if h >= w else (R[:, 0], R[:, 1], w, h / 2)
    return Line(name, scene.instance_id(name), t - along * length / 2, t + along * length / 2, across, half), None


def _image_line(cam, a_w, b_w):
    """``(u0, v0, du/dv)`` of the picture of the 3-D segment a-b (clipped to the front of the camera), or None."""
    pa, pb = cam.R @ a_w + cam.t, cam.R @ b_w + cam.t
    if cam.model != "orthographic":
        near = 1e-3
        if pa[2] < near and pb[2] < near:
            return None
        if pa[2] < near or pb[2] < near:  # clip the segment at the near plane
            s = (near - pa[2]) / (pb[2] - pa[2])
            q = pa + s * (pb - pa)
            pa, pb = (q, pb) if pa[2] < near else (pa, q)
    K = cam.K

    def proj(p):
        if cam.model == "orthographic":
            return K[0, 0] * p[0] + K[0, 2], K[1, 1] * p[1] + K[1, 2]
        return K[0, 0] * p[0] / p[2] + K[0, 2], K[1, 1] * p[1] / p[2] + K[1, 2]

    (ua, va), (ub, vb) = proj(pa), proj(pb)
    if abs(vb - va) < 1e-9:
        return None
    return ua, va, (ub - ua) / (vb - va), (min(va, vb), max(va, vb))


def _rows(cam, line: Line, clear_m: float) -> tuple[list, tuple]:
    """The rows where ``line`` can be measured, and its projected centre line (``_image_line``)."""
    centre = _image_line(cam, line.a_w, line.b_w)
    if centre is None:
        return [], (float("nan"),) * 3 + ((0.0, 0.0),)
    offsets = {"lo": -line.half_width_m, "hi": line.half_width_m,
               "LO": -line.half_width_m - clear_m, "HI": line.half_width_m + clear_m}
    edges = {k: _image_line(cam, line.a_w + d * line.across_w, line.b_w + d * line.across_w) for k, d in offsets.items()}
    if any(e is None for e in edges.values()):
        return [], centre
    v_lo, v_hi = centre[3]
    rows = []
    for v in range(max(0, math.ceil(v_lo + 0.5)), min(cam.height - 1, math.floor(v_hi - 0.5)) + 1):
        u = {k: e[0] + (v - e[1]) * e[2] for k, e in edges.items()}
        lo, hi = sorted((u["lo"], u["hi"]))
        LO, HI = sorted((u["LO"], u["HI"]))
        # the slant of the stripe across the row adds half its slope either side
        spread = 0.5 * max(abs(e[2]) for e in edges.values())
        first, last = math.ceil(LO + spread + 0.5), math.floor(HI - spread - 0.5)
        inner_first, inner_last = math.floor(lo - spread - MARGIN_PX - 0.5 + 1.0), math.ceil(hi + spread + MARGIN_PX + 0.5 - 1.0)
        if first < 0 or last > cam.width - 1 or inner_first - first < 2 or last - inner_last < 2:
            continue
        rows.append((v, first, last, inner_first, inner_last))
    return rows, centre


def prepare(ctx) -> list[View]:
    cfg, loaded = ctx.cfg, ctx.loaded
    cam = loaded.camera
    problems = []
    if cam.model != "pinhole":
        problems.append(f"camera.model: the orthographic demo compares the config's pinhole (perspective) camera with an orthographic one (got {cam.model!r})")
    if cam.has_distortion:
        problems.append("camera.distortion: perspective projection maps straight lines to straight lines only without lens distortion (all coefficients 0)")
    if loaded.scene is None:
        problems.append("scene.file: the orthographic demo needs a scene in our TOML format (its painted lines), not Mitsuba XML")
    raise_problems(problems, ctx)
    lines = []
    for i, name in enumerate(cfg.lines):
        line, bad = _line(loaded.scene, name, f"demo.lines[{i}]")
        if bad:
            problems.append(bad)
        else:
            lines.append(line)
    raise_problems(problems, ctx)
    d0 = lines[0].b_w - lines[0].a_w
    d1 = lines[1].b_w - lines[1].a_w
    d0, d1 = d0 / np.linalg.norm(d0), d1 / np.linalg.norm(d1)
    if np.linalg.norm(np.cross(d0, d1)) > 1e-9:
        problems.append(f"demo.lines: {lines[0].name!r} and {lines[1].name!r} are not parallel in the world "
                        f"({math.degrees(math.asin(min(1.0, np.linalg.norm(np.cross(d0, d1))))):.3g} degrees apart): the demonstration is about parallel lines")
    raise_problems(problems, ctx)

    def to_orthographic(raw):
        c = raw["camera"]
        for k in ("fx", "fy", "skew", "focal_length_mm", "sensor_width_mm", "fov_deg"):
            c.pop(k, None)
        c["model"] = "orthographic"
        c["metres_per_pixel"] = cfg.orthographic_width_m / cam.width
        if "position" in c:
            c["position"] = (np.asarray(c["position"], float) - cfg.orthographic_backoff_m * cam.R[2]).tolist()
        else:  # R, t: the centre moves back along the axis, t = -R C
            c["t"] = (np.asarray(c["t"], float) + cfg.orthographic_backoff_m * np.array([0.0, 0.0, 1.0])).tolist()

    ortho = ctx.variant(edit=to_orthographic, keys={"camera.metres_per_pixel": "demo.orthographic_width_m"})
    views = []
    for label, lv, key in (("perspective", loaded, "camera.look_at"), ("orthographic", ortho, "demo.orthographic_width_m")):
        c = lv.camera
        per_line, projected = [], []
        for line in lines:
            rows, centre = _rows(c, line, cfg.clear_m)
            projected.append(centre)
            slope = centre[2]
            span = (rows[-1][0] - rows[0][0]) / c.height if rows else 0.0
            if not abs(slope) <= MAX_SLOPE:
                problems.append(f"{key}: {line.name!r} runs across the {label} picture (du/dv = {slope:.3g}): "
                                f"the lines must run up it, within {math.degrees(math.atan(MAX_SLOPE)):.0f} degrees of vertical")
            elif len(rows) < MIN_ROWS or span < MIN_SPAN:
                problems.append(f"{key}: {line.name!r} can be measured in only {len(rows)} rows of the {label} picture, spanning {span:.0%} "
                                f"of its height (at least {MIN_ROWS}, spanning {MIN_SPAN:.0%}): it is out of view, or too close to "
                                "something else in it")
            per_line.append(rows)
        vp = None
        if label == "perspective":
            h = c.K @ (c.R @ d0)
            vp = h[:2] / h[2] if abs(h[2]) > 1e-12 else None
        views.append(View(label, lv, per_line, projected, vp))
    raise_problems(problems, ctx)
    return views


def measure_view(view: View, radiance: np.ndarray, ids: np.ndarray, allowed_ids: set) -> dict:
    """Fit ``u = a v + b`` to each line's measured centres; their angle and intersection (``None``: too few rows show a line)."""
    luma = np.asarray(radiance, np.float64).sum(axis=2)
    fits, centres = [], []
    for rows in view.rows:
        vs, us = [], []
        for v, first, last, a, b in rows:
            if not np.isin(ids[v, first:last + 1], list(allowed_ids)).all():
                continue
            u = stripe_centre(luma[v], first, last, a, b)
            if math.isfinite(u):
                vs.append(v)
                us.append(u)
        if len(vs) < MIN_ROWS:
            return None
        a, b, rms = fit_line(vs, us)
        fits.append((a, b, rms))
        centres.append((np.array(vs, float), np.array(us, float)))
    (a0, b0, _), (a1, b1, _) = fits
    # positive when the lines close towards the top of the picture (the gap shrinks upwards)
    (u0, v0, s0, _), (u1, v1, s1, _) = view.predicted_lines
    bottom = view.loaded.camera.height - 1.0
    sign = 1.0 if (u1 + (bottom - v1) * s1) - (u0 + (bottom - v0) * s0) >= 0 else -1.0
    angle = sign * math.degrees(math.atan(a1) - math.atan(a0))
    pred = sign * math.degrees(math.atan(s1) - math.atan(s0))
    vp = None
    if abs(a0 - a1) > 1e-12:
        v = (b1 - b0) / (a0 - a1)
        vp = np.array([a0 * v + b0, v])
    return {"fits": fits, "centres": centres, "angle_deg": angle, "predicted_angle_deg": pred, "vanishing_point": vp}


def run(ctx, views: list[View], progress=None) -> Outcome:
    scene = ctx.loaded.scene
    line_ids = {scene.instance_id(n) for n in ctx.cfg.lines}
    flat = set(line_ids)
    normal = np.array([0.0, 0.0, 1.0])
    up = scene.object(ctx.cfg.lines[0]).rotation_matrix() @ normal
    for i, obj in enumerate(scene.objects, start=1):
        if obj.shape == "rectangle" and abs(abs(obj.rotation_matrix() @ normal @ up) - 1.0) < 1e-9:
            flat.add(i)  # the flat surfaces the lines lie on (asphalt, the other paint)
    frames = []
    done = 0
    for view in views:  # a perspective and an orthographic kernel: one each
        frames += render_all([view.loaded], progress, first_index=len(frames), done_before=done, total=len(views))
        done += 1
    results = [measure_view(v, f.radiance, f.ground_truth["id"], flat) for v, f in zip(views, frames)]
    raise_problems([f"{'camera.look_at' if v.label == 'perspective' else 'demo.orthographic_width_m'}: fewer than {MIN_ROWS} rows of the "
                    f"{v.label} picture show a line between clear asphalt: something stands in front of the lines"
                    for v, m in zip(views, results) if m is None], ctx)
    rows = []
    for v, m in zip(views, results):
        rows.append(Row(f"angle between the parallel lines, {v.label}", m["predicted_angle_deg"] if v.label == "perspective" else 0.0,
                        m["angle_deg"], "deg", TOLERANCE_DEG))
    p, mp = views[0], results[0]
    if p.vanishing_point is not None and mp["vanishing_point"] is not None:
        rows.append(Row("vanishing point u, perspective", float(p.vanishing_point[0]), float(mp["vanishing_point"][0]), "px", TOLERANCE_VP_PX))
        rows.append(Row("vanishing point v, perspective", float(p.vanishing_point[1]), float(mp["vanishing_point"][1]), "px", TOLERANCE_VP_PX))
    fig = orthographic_figure(ctx, views, frames, results, rows)
    r_p, r_o = rows[0], rows[1]
    line = (f"angle between parallel road lines: perspective predicted {r_p.predicted:.3f} deg, measured {r_p.measured:.3f} deg "
            f"(error {r_p.error:+.4f}); orthographic predicted 0, measured {r_o.measured:.4f} deg "
            f"(tolerance {TOLERANCE_DEG:g} deg)")
    if len(rows) > 2:
        line += f"; vanishing point within {max(abs(rows[2].error), abs(rows[3].error)):.3f} px of K R d (tolerance {TOLERANCE_VP_PX:g} px)"
    return Outcome(rows, fig, line)


# ------------------------------------------------------------------ the figure
def _draw_fit(ax, a: float, b: float, v0: float, v1: float, colour: str) -> None:
    v = np.array([v0, v1])
    ax.plot(a * v + b, v, color=colour, lw=1.3, ls=(0, (5, 3)))


def orthographic_figure(ctx, views, frames, results, rows):
    """Both pictures with the fitted lines; the gap between the lines against the row; the formulas."""
    fig = new_figure((13.33, 8.6))
    gs = fig.add_gridspec(2, 2, height_ratios=[1.45, 1.0], width_ratios=[1.0, 1.0])
    cyan = "#00c8ff"
    for k, (view, fr, m, r) in enumerate(zip(views, frames, results, rows)):
        ax = fig.add_subplot(gs[0, k])
        cam = view.loaded.camera
        if view.label == "perspective":
            title = (f"perspective: (x, y, z) → (f x/z, f y/z)\nthe parallel lines meet at {r.measured:.3f}° "
                     f"(predicted {r.predicted:.3f}°)")
        else:
            title = (f"orthographic: (x, y, z) → (x, y) / m, m = {cam.metres_per_pixel:g} m/px\n"
                     f"the lines stay parallel: {r.measured:+.4f}° (predicted 0°)")
        show_picture(ax, fr.image, title, fontsize=10.5)
        top = 0.0
        vp = m["vanishing_point"]
        if view.label == "perspective" and vp is not None and -0.5 <= vp[1] <= cam.height:
            top = vp[1]
        for (a, b, _), (vs, us) in zip(m["fits"], m["centres"]):
            _draw_fit(ax, a, b, top, cam.height - 0.5, cyan)
            ax.plot(us[::10], vs[::10], ls="none", marker=".", ms=2.5, color="#ff3d7f")
        if view.label == "perspective" and view.vanishing_point is not None and vp is not None:
            ax.plot(*view.vanishing_point, marker="x", ms=11, mew=2, color="k", label="predicted K R d")
            ax.plot(*vp, marker="o", ms=9, mfc="none", mew=1.8, color="#ff3d7f", label="measured: the fitted lines meet")
            ax.legend(loc="lower right", fontsize=8.5, framealpha=0.85)
        ax.set_xlim(-0.5, cam.width - 0.5)
        ax.set_ylim(cam.height - 0.5, -0.5)

    ax = fig.add_subplot(gs[1, 0])
    styles = {"perspective": ACCENT[0], "orthographic": ACCENT[1]}
    for view, m in zip(views, results):
        (vl, ul), (vr, ur) = m["centres"]
        common, il, ir = np.intersect1d(vl, vr, return_indices=True)
        gap = ur[ir] - ul[il]
        cam = view.loaded.camera
        v = np.linspace(0, cam.height - 1, 200)
        (ul0, vl0, sl, _), (ur0, vr0, sr, _) = view.predicted_lines  # the model's lines
        pred = (ur0 + (v - vr0) * sr) - (ul0 + (v - vl0) * sl)
        ax.plot(v, pred, **{**PREDICTED_STYLE, "color": styles[view.label]}, label=f"{view.label}: the model")
        ax.plot(common[::8], gap[::8], ls="none", marker="o", ms=4, mfc="none", mew=1.2, color=styles[view.label],
                label=f"{view.label}: measured")
    ax.set_xlabel("picture row v (px, 0 = top)")
    ax.set_ylabel("distance between the lines (px)")
    ax.set_ylim(bottom=0)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8.5, loc="upper left")
    ax.set_title("distant things are smaller in perspective only", fontsize=10.5)

    ax = fig.add_subplot(gs[1, 1])
    ax.axis("off")
    text = ["Lines parallel in the world (direction d):",
            "  perspective: they meet at the vanishing point K R d",
            "  orthographic: they stay parallel, no vanishing point", "",
            "Measured: each line's centre in every picture row (its",
            "centroid above the asphalt); a straight line u = a v + b",
            "through each; the angle between them, where they cross.", ""]
    for r in rows:
        text.append(f"{r.quantity}:\n    predicted {r.predicted:.3f} {r.unit}, measured {r.measured:.3f} {r.unit}, "
                    f"error {r.error:+.4f} (tolerance ±{r.tolerance:g})")
    ax.text(0.0, 1.0, "\n".join(text), va="top", ha="left", fontsize=9.5,
            bbox={"boxstyle": "round,pad=0.6", "fc": "#fffbe8", "ec": "0.6"}, transform=ax.transAxes)
    fig.suptitle("Perspective against orthographic projection: the same road, the same viewing direction", fontsize=14)
    return fig
