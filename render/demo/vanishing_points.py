"""``render demo vanishing_points``: parallel lines meet, the horizon, and the focal length from three vanishing points.

The lecture: under a pinhole camera ``x ~ K [R | t] X`` the points of a
line with direction ``d`` go, as they recede, to the vanishing point
``v ~ K R d``, the same for every line parallel to it. Planes of normal
``n`` share the vanishing line ``l ~ K^-T R n``: for the ground, the
horizon, on which the vanishing points of all horizontal directions lie.
Three orthogonal directions ``d1, d2, d3`` give ``v_i^T w v_j = 0`` for
``i != j``, ``w = K^-T K^-1`` the image of the absolute conic: with square
pixels and no skew, three equations for ``w``'s three unknown ratios, so
one picture of a box measures its camera (single-view metrology:
the principal point is the orthocentre of the triangle of the vanishing
points, and ``f^2 = -(v1 - p) . (v2 - p)``).

The demo renders a street corner (``scenes/demos/street_corner.toml``)
through the config's pinhole camera, looking up at a block of flats
(``[demo] box``) whose every edge runs along one of its three axes: none of
them parallel to the picture, so all three vanishing points are finite
(three-point perspective).

**What is measured.** ``cv2.createLineSegmentDetector`` finds the straight
segments on the rendered picture (its linear radiance as 8-bit grey,
segments of :data:`MIN_LENGTH_PX` or more). The model says only where to
look: a segment joins a family when it points, within
:data:`ASSIGN_DEG`, at that family's predicted vanishing point and at no
other (the windows, cornices, corners, kerbs and lamp posts; the trees'
outlines belong to none). Each family's vanishing point is then fitted to
its segments alone (:func:`fit_vanishing_point`: least squares of the
distances of the segments' end points from the lines through their
midpoints and the vanishing point, weighted by length, on the sphere of
homogeneous points so that a far vanishing point is no harder than a near
one). The horizon is the line through the two horizontal vanishing points;
``K`` (``fx = fy``, ``cx``, ``cy``) is solved from the three
(:func:`calibrate_from_vanishing_points`), never seeing the configured one.

**Predicted.** ``K R d`` for each axis ``d`` of the box; the horizon
``K^-T R n`` (``n`` world up): its tilt and its height at the image centre
column; the configured ``fx``, ``cx``, ``cy``.

**Tolerance.** OpenCV's detector (at its own scale 1, :data:`LSD_SCALE`)
puts a box-filtered edge within 0.002 px on a synthetic picture; on these
renders the segments' end points lie 0.08 to 0.15 px rms from the fitted
lines, and most segments are short window edges (20 to 50 px), so a
family's direction is good to a few hundredths of a degree: over four
seeds at ``--quick`` the vanishing points came within 0.053 degrees of
``K R d``, within 0.004 at the shipped size. A vanishing
point's tolerance is :data:`TOLERANCE_DEG` of direction, converted to
pixels where it lies (``(f^2 + r^2) / f`` px per radian at ``r`` px from
the principal point: a far vanishing point moves many pixels for a small
turn). The horizon, from the two horizontal points: its tilt within
:data:`TOLERANCE_HORIZON_DEG` (measured: up to 0.005 degrees), its height
within :data:`TOLERANCE_HORIZON_PX` (measured: up to 0.4 px). The focal
length from the three points came within 0.06 % of ``fx`` and the
principal point within 0.5 px; the tolerances, :data:`TOLERANCE_F_REL` and
:data:`TOLERANCE_PP_PX`, are about six times those.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .base import DemoCfg, Outcome, Row, find_object, raise_problems, render_all
from .plot import ACCENT, new_figure, show_picture

NAME = "vanishing_points"
CONCEPT = "parallel lines meet at vanishing points; the horizon; three orthogonal directions give the focal length"
#: a vanishing point's tolerance as a direction (degrees), converted to pixels where it lies
TOLERANCE_DEG = 0.1
#: the horizon: its tilt (degrees) and its height at the image centre column (pixels)
TOLERANCE_HORIZON_DEG = 0.05
TOLERANCE_HORIZON_PX = 2.0
#: the focal length recovered from the three vanishing points (relative) and the principal point (pixels)
TOLERANCE_F_REL = 0.004
TOLERANCE_PP_PX = 3.0
#: the detector's own scale: 1 (its default 0.8 first resamples the picture, which moved a synthetic box-filtered
#: edge by -0.115 px; at 1 it came within 0.002 px)
LSD_SCALE = 1.0
#: segments shorter than this (pixels) are not used
MIN_LENGTH_PX = 15.0
#: a segment joins a family when it points at its predicted vanishing point within this angle (degrees), and at no other
ASSIGN_DEG = 1.0
#: a family needs this many segments
MIN_SEGMENTS = 8
#: a family whose direction is within this angle (degrees) of the picture plane has its vanishing point too far out
MIN_RECEDE_DEG = 5.0
#: the names of the three families: the box's local axes
AXES = ("x", "y", "z")


class Cfg(DemoCfg):
    """``[demo]`` of ``render demo vanishing_points``."""

    #: a box of the scene standing upright: its three axes are the three directions of the line families
    box: str = "building"


@dataclass
class Plan:
    loaded: object
    directions: np.ndarray       # (3, 3) unit world directions, one per row (the box's axes)
    vertical: int                # the row of the upright one
    predicted: np.ndarray        # (3, 2) K R d in pixels
    pose_key: str


def _pose_key(raw: dict) -> str:
    return "camera.look_at" if "position" in raw.get("camera", {}) else "camera.R"


def prepare(ctx) -> Plan:
    cfg, loaded = ctx.cfg, ctx.loaded
    cam = loaded.camera
    problems = []
    if cam.model != "pinhole":
        problems.append(f"camera.model: vanishing points are the pinhole camera's K R d (got {cam.model!r})")
    if cam.has_distortion:
        problems.append("camera.distortion: straight lines stay straight only without lens distortion (all coefficients 0)")
    if abs(cam.K[0, 1]) > 1e-12 or abs(cam.fx - cam.fy) > 1e-9 * cam.fx:
        problems.append("camera.fy: the three vanishing points give the focal length of square pixels without skew (fx = fy, skew 0)")
    if loaded.scene is None:
        problems.append("scene.file: the vanishing_points demo needs a scene in our TOML format (its box), not Mitsuba XML")
    raise_problems(problems, ctx)
    obj, problem = find_object(loaded.scene, cfg.box, "demo.box")
    raise_problems([problem] if problem else [], ctx)
    if obj.shape != "box":
        raise_problems([f"demo.box: {cfg.box!r} must be a box (its axes are the line families; got a {obj.shape})"], ctx)
    directions = obj.rotation_matrix().T.copy()  # rows: the box's local x, y, z axes in the world
    vertical = int(np.argmax(np.abs(directions[:, 1])))
    if abs(abs(directions[vertical, 1]) - 1.0) > 1e-9:
        raise_problems([f"demo.box: {cfg.box!r} must stand upright (one axis along world y): the horizon is the vanishing "
                        "line of the ground, on which the other two must lie"], ctx)
    key = _pose_key(ctx.raw)
    predicted = []
    for name, d in zip(AXES, directions):
        dc = cam.R @ d
        recede = math.degrees(math.asin(min(1.0, abs(dc[2]))))
        if recede < MIN_RECEDE_DEG:
            problems.append(f"{key}: the lines along the box's {name} axis are {recede:.2f} degrees from parallel to the picture "
                            f"(at least {MIN_RECEDE_DEG:g}): their vanishing point is at infinity or nearly, so there is no "
                            "three-point perspective to measure; turn or tilt the camera so that all three directions recede")
            predicted.append((math.nan, math.nan))
            continue
        h = cam.K @ dc
        predicted.append((h[0] / h[2], h[1] / h[2]))
    raise_problems(problems, ctx)
    return Plan(loaded, directions, vertical, np.array(predicted), key)


# ------------------------------------------------------------------ the measurement
def detect_segments(radiance: np.ndarray) -> np.ndarray:
    """Straight segments of a linear picture, ``(N, 4)`` rows ``u1, v1, u2, v2`` (pixels, OpenCV convention).

    ``cv2.createLineSegmentDetector`` on the luminance sum scaled to 8 bits
    (99.5th percentile to 255: linear, as the boards are detected, so that
    no gamma bends an edge's profile); segments shorter than
    :data:`MIN_LENGTH_PX` are dropped.
    """
    import cv2

    luma = np.asarray(radiance, np.float64).sum(axis=2)
    top = float(np.percentile(luma, 99.5))
    gray = np.clip(luma / top * 255.0, 0, 255).astype(np.uint8) if top > 0 else np.zeros(luma.shape, np.uint8)
    found = cv2.createLineSegmentDetector(cv2.LSD_REFINE_STD, LSD_SCALE).detect(gray)[0]
    seg = np.zeros((0, 4)) if found is None else found.reshape(-1, 4).astype(np.float64)
    length = np.hypot(seg[:, 2] - seg[:, 0], seg[:, 3] - seg[:, 1])
    return seg[length >= MIN_LENGTH_PX]


def _pointing_deg(seg: np.ndarray, vp: np.ndarray) -> np.ndarray:
    """Angle (degrees) between each segment and the line from its midpoint to ``vp`` (pixels)."""
    m = (seg[:, :2] + seg[:, 2:]) / 2.0
    t = seg[:, 2:] - seg[:, :2]
    to = vp[None, :] - m
    cos = np.abs((t * to).sum(axis=1)) / (np.linalg.norm(t, axis=1) * np.linalg.norm(to, axis=1))
    return np.degrees(np.arccos(np.clip(cos, 0.0, 1.0)))


def assign(seg: np.ndarray, predicted: np.ndarray) -> np.ndarray:
    """Family index of every segment (-1: none, or more than one), from the predicted vanishing points."""
    near = np.stack([_pointing_deg(seg, vp) <= ASSIGN_DEG for vp in predicted])
    family = np.argmax(near, axis=0)
    family[near.sum(axis=0) != 1] = -1
    return family


def _residuals(V: np.ndarray, p1: np.ndarray, p2: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Distance (pixels) of each segment's end point from the line through its midpoint and the homogeneous point ``V``, times sqrt(weight)."""
    m = np.c_[(p1 + p2) / 2.0, np.ones(len(p1))]
    lines = np.cross(m, V[None, :])
    return np.sqrt(w) * ((lines[:, :2] * p1).sum(axis=1) + lines[:, 2]) / np.hypot(lines[:, 0], lines[:, 1])


def fit_vanishing_point(seg: np.ndarray, scale: float, centre: np.ndarray) -> np.ndarray:
    """Least-squares vanishing point of segments ``(N, 4)``; pixels, ``(2,)`` (the point may be far outside the picture).

    The point is a unit 3-vector ``V`` in coordinates centred on ``centre``
    and divided by ``scale`` (the picture's size, not a focal length: the
    fit knows nothing of ``K``), so a far point is as well conditioned as a
    near one. Start: the smallest eigenvector of ``sum w l l^T`` over the
    segments' lines ``l`` (algebraic); then Gauss-Newton on the end-point
    distances (:func:`_residuals`) by ``scipy.optimize.least_squares``,
    weights the segments' lengths.
    """
    from scipy.optimize import least_squares

    p1 = (seg[:, :2] - centre) / scale
    p2 = (seg[:, 2:] - centre) / scale
    w = np.hypot(*(p2 - p1).T)
    lines = np.cross(np.c_[p1, np.ones(len(p1))], np.c_[p2, np.ones(len(p2))])
    lines /= np.hypot(lines[:, 0], lines[:, 1])[:, None]
    V0 = np.linalg.eigh((lines * w[:, None]).T @ lines)[1][:, 0]

    def f(a):  # V on the sphere: two angles
        V = np.array([math.sin(a[0]) * math.cos(a[1]), math.sin(a[0]) * math.sin(a[1]), math.cos(a[0])])
        return _residuals(V, p1, p2, w)

    V0 = V0 if V0[2] >= 0 else -V0
    a0 = np.array([math.acos(np.clip(V0[2], -1.0, 1.0)), math.atan2(V0[1], V0[0])])
    a = least_squares(f, a0, x_scale=1e-3, xtol=1e-15, ftol=1e-15, gtol=1e-15).x
    V = np.array([math.sin(a[0]) * math.cos(a[1]), math.sin(a[0]) * math.sin(a[1]), math.cos(a[0])])
    return centre + scale * V[:2] / V[2]


def calibrate_from_vanishing_points(vps: np.ndarray) -> tuple[float, float, float]:
    """``(f, cx, cy)`` (pixels) from three vanishing points of orthogonal directions, ``(3, 2)`` pixels.

    Square pixels, no skew: the image of the absolute conic is
    ``w = [[1, 0, -cx], [0, 1, -cy], [-cx, -cy, cx^2 + cy^2 + f^2]]`` up to
    scale, i.e. ``[[w1, 0, w2], [0, w1, w3], [w2, w3, w4]]``; each pair of
    orthogonal directions gives ``v_i^T w v_j = 0``, linear in ``(w1, w2,
    w3, w4)`` (Hartley & Zisserman, section 8.8): the null vector of the
    3 x 4 system, then ``cx = -w2/w1``, ``cy = -w3/w1``,
    ``f^2 = w4/w1 - cx^2 - cy^2``.
    """
    h = np.c_[vps, np.ones(3)]
    A = []
    for i, j in ((0, 1), (0, 2), (1, 2)):
        a, b = h[i], h[j]
        A.append([a[0] * b[0] + a[1] * b[1], a[0] * b[2] + a[2] * b[0], a[1] * b[2] + a[2] * b[1], a[2] * b[2]])
    w = np.linalg.svd(np.array(A))[2][-1]
    w1, w2, w3, w4 = w / w[0]
    cx, cy = -w2, -w3
    f2 = w4 - cx * cx - cy * cy
    return (math.sqrt(f2) if f2 > 0 else math.nan), cx, cy


def horizon(vp_a: np.ndarray, vp_b: np.ndarray, u: float) -> tuple[float, float]:
    """Tilt (degrees, clockwise in the picture) and height ``v`` at column ``u`` of the line through two points."""
    d = vp_b - vp_a
    if d[0] < 0:
        d = -d
    tilt = math.degrees(math.atan2(d[1], d[0]))
    return tilt, float(vp_a[1] + (u - vp_a[0]) * d[1] / d[0])


def predicted_horizon(cam, up: np.ndarray) -> tuple[float, float]:
    """Tilt and height at ``u = cx`` of the ground's vanishing line ``l = K^-T R n``."""
    l = np.linalg.inv(cam.K).T @ (cam.R @ up)
    tilt = math.degrees(math.atan2(-l[0], l[1]))  # direction (l1, -l0) of a u v + c = 0 ... made to point right
    if abs(tilt) > 90:
        tilt -= math.copysign(180.0, tilt)
    cx = cam.K[0, 2]
    return tilt, float(-(l[0] * cx + l[2]) / l[1])


def vp_tolerance_px(cam, vp: np.ndarray) -> float:
    """:data:`TOLERANCE_DEG` of direction as pixels at ``vp``: ``(f^2 + r^2) / f`` px per radian, ``r`` from the principal point."""
    f = cam.fx
    r2 = float(np.sum((vp - cam.K[:2, 2]) ** 2))
    return math.radians(TOLERANCE_DEG) * (f * f + r2) / f


def run(ctx, plan: Plan, progress=None) -> Outcome:
    cam = plan.loaded.camera
    frame = render_all([plan.loaded], progress)[0]
    seg = detect_segments(frame.radiance)
    family = assign(seg, plan.predicted)
    counts = [int(np.sum(family == k)) for k in range(3)]
    raise_problems([f"{plan.pose_key}: only {n} straight segments of the box's {AXES[k]} lines were found in the picture (at least "
                    f"{MIN_SEGMENTS}): the box is out of view, too small, or hidden" for k, n in enumerate(counts) if n < MIN_SEGMENTS], ctx)
    scale, centre = float(max(cam.width, cam.height)), np.array([(cam.width - 1) / 2.0, (cam.height - 1) / 2.0])
    measured = np.array([fit_vanishing_point(seg[family == k], scale, centre) for k in range(3)])
    rows = []
    for k in range(3):
        tol = vp_tolerance_px(cam, plan.predicted[k])
        for c, axis in enumerate("uv"):
            rows.append(Row(f"vanishing point {axis} of the box's {AXES[k]} lines", float(plan.predicted[k, c]), float(measured[k, c]), "px", tol))
    flat = [k for k in range(3) if k != plan.vertical]
    up = np.array([0.0, 1.0, 0.0])
    tilt_p, height_p = predicted_horizon(cam, up)
    tilt_m, height_m = horizon(measured[flat[0]], measured[flat[1]], cam.K[0, 2])
    rows.append(Row("horizon tilt (line through the two horizontal vanishing points)", tilt_p, tilt_m, "deg", TOLERANCE_HORIZON_DEG))
    rows.append(Row("horizon height v at the image centre column", height_p, height_m, "px", TOLERANCE_HORIZON_PX))
    f_m, cx_m, cy_m = calibrate_from_vanishing_points(measured)
    rows.append(Row("focal length fx from the three vanishing points", cam.fx, f_m, "px", TOLERANCE_F_REL * cam.fx))
    rows.append(Row("principal point cx (orthocentre of the vanishing points)", cam.K[0, 2], cx_m, "px", TOLERANCE_PP_PX))
    rows.append(Row("principal point cy (orthocentre of the vanishing points)", cam.K[1, 2], cy_m, "px", TOLERANCE_PP_PX))
    result = {"segments": seg, "family": family, "measured": measured, "horizon": (tilt_m, height_m), "K": (f_m, cx_m, cy_m)}
    fig = vanishing_figure(ctx, plan, frame, result, rows)
    worst_vp = max(abs(r.error) / r.tolerance * TOLERANCE_DEG for r in rows[:6])
    line = (f"v = K R d for the box's 3 axes ({sum(counts)} OpenCV segments): largest vanishing-point error {worst_vp:.3f} deg of direction "
            f"(tolerance {TOLERANCE_DEG:g}); horizon tilt {tilt_m:+.3f} deg (predicted {tilt_p:+.3f}), height {height_m:.2f} px "
            f"(predicted {height_p:.2f}); fx from the 3 vanishing points {f_m:.2f} px, configured {cam.fx:.2f} px "
            f"(error {(f_m - cam.fx) / cam.fx:+.3%}, tolerance {TOLERANCE_F_REL:.1%})")
    return Outcome(rows, fig, line)


# ------------------------------------------------------------------ the figure
def vanishing_figure(ctx, plan, frame, result, rows):
    """The picture with its segments by family; the picture plane beyond the frame with the lines, the points, the horizon."""
    from matplotlib.patches import Rectangle

    cam = plan.loaded.camera
    W, H = cam.width, cam.height
    seg, family, measured = result["segments"], result["family"], result["measured"]
    colours = [ACCENT[0], ACCENT[2], ACCENT[4]]
    fig = new_figure((13.33, 7.8))
    gs = fig.add_gridspec(1, 2, width_ratios=[1.2, 1.0])
    left = gs[0, 0].subgridspec(2, 1, height_ratios=[1.0, 0.36])
    ax = fig.add_subplot(left[0, 0])
    show_picture(ax, frame.image, "the street corner: OpenCV's line segments, one colour per direction", fontsize=10.5)
    for k in range(3):
        for s in seg[family == k]:
            ax.plot(s[[0, 2]], s[[1, 3]], color=colours[k], lw=1.4)
    for s in seg[family < 0]:
        ax.plot(s[[0, 2]], s[[1, 3]], color="0.6", lw=0.8)
    ax.set_xlim(-0.5, W - 0.5)
    ax.set_ylim(H - 0.5, -0.5)

    ax = fig.add_subplot(gs[0, 1])
    pts = np.vstack([measured, [[-0.5, -0.5], [W - 0.5, H - 0.5]]])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    pad = 0.06 * (hi - lo)
    ax.imshow(frame.image, extent=(-0.5, W - 0.5, H - 0.5, -0.5), zorder=0)
    ax.add_patch(Rectangle((-0.5, -0.5), W, H, fill=False, ec="k", lw=1.0))
    for k in range(3):
        mine = seg[family == k]
        longest = mine[np.argsort(-np.hypot(mine[:, 2] - mine[:, 0], mine[:, 3] - mine[:, 1]))[:12]]
        for s in longest:  # extended from its far end to the vanishing point
            far = s[:2] if np.sum((s[:2] - measured[k]) ** 2) > np.sum((s[2:] - measured[k]) ** 2) else s[2:]
            ax.plot([far[0], measured[k, 0]], [far[1], measured[k, 1]], color=colours[k], lw=0.7, alpha=0.7)
        ax.plot(*plan.predicted[k], marker="x", ms=12, mew=2.2, color="k", zorder=5)
        ax.plot(*measured[k], marker="o", ms=11, mfc="none", mew=2.0, color=colours[k], zorder=6,
                label=f"{AXES[k]} lines: ({measured[k, 0]:.0f}, {measured[k, 1]:.0f}) px")
    flat = [k for k in range(3) if k != plan.vertical]
    a, b = measured[flat[0]], measured[flat[1]]
    us = np.array([lo[0] - pad[0], hi[0] + pad[0]])
    ax.plot(us, a[1] + (us - a[0]) * (b[1] - a[1]) / (b[0] - a[0]), color="#b2182b", lw=1.6, label="horizon: through the two horizontal points")
    f_m, cx_m, cy_m = result["K"]
    tri = np.vstack([measured, measured[:1]])
    ax.plot(tri[:, 0], tri[:, 1], color="0.35", lw=0.9, ls=(0, (4, 3)))
    ax.plot(cx_m, cy_m, marker="+", ms=14, mew=2.0, color="#b2182b", label=f"orthocentre = principal point ({cx_m:.1f}, {cy_m:.1f})")
    ax.plot([], [], ls="none", marker="x", ms=10, mew=2, color="k", label="predicted K R d")
    ax.set_xlim(lo[0] - pad[0], hi[0] + pad[0])
    ax.set_ylim(hi[1] + pad[1], lo[1] - pad[1])
    ax.set_aspect("equal")
    ax.set_xlabel("u (px)")
    ax.set_ylabel("v (px)")
    ax.grid(True, alpha=0.25)
    ax.legend(fontsize=8, loc="center right", framealpha=0.9)
    ax.set_title("the picture plane beyond the frame: the lines meet at their vanishing points", fontsize=10.5)
    ax = fig.add_subplot(left[1, 0])
    ax.axis("off")
    text = ["v = K R d: one vanishing point per direction d;  horizon l = K⁻ᵀ R n (n up);",
            "square pixels: p = orthocentre of the three points,  f² = −(v₁ − p)·(v₂ − p)", ""]
    for k in range(3):
        u, v = rows[2 * k], rows[2 * k + 1]
        text.append(f"{AXES[k]} lines: predicted ({u.predicted:.1f}, {v.predicted:.1f}), measured ({u.measured:.1f}, {v.measured:.1f}) px "
                    f"(±{u.tolerance:.2g} px = {TOLERANCE_DEG:g}°)")
    tilt, height, fx, cx, cy = rows[6:11]
    text.append(f"horizon: tilt {tilt.measured:+.3f}° (predicted {tilt.predicted:+.3f}°), at u = cx v = {height.measured:.2f} px "
                f"(predicted {height.predicted:.2f})")
    text.append(f"from the 3 points: fx = {fx.measured:.2f} px (configured {fx.predicted:.2f}, {fx.error / fx.predicted:+.2%}), "
                f"p = ({cx.measured:.1f}, {cy.measured:.1f}) px (configured ({cx.predicted:.1f}, {cy.predicted:.1f}))")
    note = ax.text(0.0, 0.95, "\n".join(text), va="top", ha="left", fontsize=9,
                   bbox={"boxstyle": "round,pad=0.5", "fc": "#fffbe8", "ec": "0.6"}, transform=ax.transAxes)
    note.set_in_layout(False)  # the box may reach beyond its (empty) axes: the picture keeps its size
    fig.suptitle("Vanishing points: parallel lines meet, the horizon, and the focal length from one picture", fontsize=14)
    return fig
