"""The figures of the demonstrations (one function per demo; nothing is saved here)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from .plot import ACCENT, MEASURED_STYLE, PREDICTED_STYLE, formula_box, new_figure, show_picture

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure


# ------------------------------------------------------------------ plan views
def _footprints(scene):
    """``(kind, data, name)`` of every object seen from above (x right, z down the page)."""
    out = []
    for obj in scene.objects:
        M = obj.to_world()
        R, t = M[:3, :3], M[:3, 3]
        if obj.shape in ("sphere", "cylinder", "disk") and obj.shape != "disk":
            r = obj.radius * float(obj.scale_vector()[0])
            out.append(("circle", (t[0], t[2], r), obj.name))
        elif obj.shape == "box":
            sx, sy, sz = (np.asarray(obj.size) / 2.0)
            corners = np.array([[a * sx, 0.0, b * sz] for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1))])
            p = (R @ corners.T).T + t
            out.append(("polygon", p[:, [0, 2]], obj.name))
        elif obj.shape in ("rectangle", "chessboard"):
            n = R[:, 2]
            if abs(n[1]) > 0.9:  # floor, ceiling, rugs: not drawn
                continue
            w = obj.size[0] / 2.0 if obj.shape == "rectangle" else obj.board_size_m()[0] / 2.0
            p = (R @ np.array([[-w, 0, 0], [w, 0, 0]]).T).T + t
            out.append(("line", p[:, [0, 2]], obj.name))
    return out


def _ray_reach(origin: np.ndarray, d: np.ndarray, walls: list, far: float = 50.0) -> float:
    """Distance along a ray in the plan (x, z) to the first wall segment it meets."""
    best = far
    for seg in walls:
        a, b = np.asarray(seg[0], float), np.asarray(seg[1], float)
        e = b - a
        det = d[0] * (-e[1]) - d[1] * (-e[0])
        if abs(det) < 1e-12:
            continue
        r = a - origin
        t = (r[0] * (-e[1]) - r[1] * (-e[0])) / det
        s = (d[0] * r[1] - d[1] * r[0]) / det
        if t > 1e-9 and -1e-9 <= s <= 1 + 1e-9:
            best = min(best, t)
    return best


def plan_view(ax: Axes, scene, highlight_prefix: str = "ruler") -> None:
    """Draw the scene from above: walls as lines, furniture as outlines."""
    from matplotlib.patches import Circle, Polygon

    for kind, data, name in _footprints(scene):
        hl = name is not None and name.startswith(highlight_prefix)
        if kind == "circle":
            ax.add_patch(Circle(data[:2], data[2], fill=True, fc="0.85", ec="0.45", lw=0.8))
        elif kind == "polygon":
            ax.add_patch(Polygon(data, closed=True, fill=True, fc="0.85", ec="0.45", lw=0.8))
        else:
            ax.plot(data[:, 0], data[:, 1], color="k" if hl else "0.3", lw=3.0 if hl else 1.5, ls=(0, (1, 1)) if hl else "-",
                    solid_capstyle="butt")
    ax.set_aspect("equal")
    ax.invert_yaxis()
    ax.set_xlabel("x (m)")
    ax.set_ylabel("z (m)")


# ------------------------------------------------------------------ fov
def fov_figure(ctx, pictures, frames, fits, rows) -> Figure:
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
    walls = [data for kind, data, _ in _footprints(scene) if kind == "line"]
    for k in range(n):
        half = math.radians(rows[k].measured) / 2.0
        colour = ACCENT[k % len(ACCENT)]
        pts = [(c[0], c[2])]
        for a in np.linspace(heading - half, heading + half, 64):
            d = np.array([math.sin(a), math.cos(a)])
            pts.append(tuple(np.array([c[0], c[2]]) + _ray_reach(np.array([c[0], c[2]]), d, walls) * d))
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


# ------------------------------------------------------------------ orthographic
def _draw_fit(ax, a: float, b: float, v0: float, v1: float, colour: str) -> None:
    v = np.array([v0, v1])
    ax.plot(a * v + b, v, color=colour, lw=1.3, ls=(0, (5, 3)))


def orthographic_figure(ctx, views, frames, results, rows) -> Figure:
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


# ------------------------------------------------------------------ distortion
def _k1_text(k1: float) -> str:
    return "0" if k1 == 0 else f"{k1:+g}"


def _kind(k1: float) -> str:
    return "barrel" if k1 < 0 else "pincushion" if k1 > 0 else "no distortion"


def _draw_line_fit(ax, grid: np.ndarray, colour: str) -> None:
    """Corners of the top row and left column, and the chords through their ends."""
    for pts in (grid[0], grid[:, 0]):
        ax.plot(pts[:, 0], pts[:, 1], color=colour, lw=1.2, marker="o", ms=2.2)
        ax.plot(pts[[0, -1], 0], pts[[0, -1], 1], color="k", lw=0.9, ls=(0, (4, 2)))


def distortion_figure(ctx, settings, frames, photo_frames, results, rows) -> Figure:
    """Photographs and boards through barrel, none and pincushion; sagitta against k1; the board undistorted."""
    from dataclasses import replace

    from .distortion import _grid_world, line_sagittas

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
                    f"tolerance ±{TOL(rows):g} px", loc="lower left", fontsize=9)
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


def TOL(rows) -> float:  # noqa: N802 - the tolerance every row states (the same for all)
    return rows[0].tolerance


# ------------------------------------------------------------------ vignetting
def vignetting_figure(ctx, cameras, frames, photos, results, rows) -> Figure:
    """Photographs and flat fields through both lenses; relative illumination against theta; the residuals."""
    from .vignetting import law

    fig = new_figure((13.33, 7.8))
    gs = fig.add_gridspec(1, 2, width_ratios=[1.0, 1.05])
    pics = [(f"{c.label}: a photograph", p.image) for c, p in zip([c for c in cameras if c.picture is not None], photos)]
    pics += [(f"{c.label}: the flat field", f.image) for c, f in zip(cameras, frames)]
    ncol = 2 if len(pics) > 1 else 1
    left = gs[0].subgridspec((len(pics) + ncol - 1) // ncol, ncol)
    for k, (title, img) in enumerate(pics):
        ax = fig.add_subplot(left[k // ncol, k % ncol])
        show_picture(ax, img, title, fontsize=9.5)
    right = gs[1].subgridspec(2, 1, height_ratios=[1.7, 1.0])
    ax = fig.add_subplot(right[0, 0])
    ax2 = fig.add_subplot(right[1, 0])
    t = np.linspace(0.0, math.pi / 2, 300)
    for k, (c, m) in enumerate(zip(cameras, results)):
        colour = ACCENT[k % len(ACCENT)]
        name = "cos⁴θ" if c.law == "cos4" else "sin θ / θ"
        top_deg = max(m["centre_deg"].max(), 1.0)
        tt = t[np.degrees(t) <= top_deg + 10]
        ax.plot(np.degrees(tt), law(c.law, tt), color=colour, lw=1.5, label=f"{c.label}: predicted {name}")
        ax.plot(m["centre_deg"], m["measured"], ls="none", marker="o", ms=5, mfc="none", mew=1.5, color=colour,
                label=f"{c.label}: measured (raw DN, rings of {ctx.cfg.bin_deg:g}°)")
        ax2.errorbar(m["centre_deg"], m["measured"] - m["predicted"], yerr=m["stderr"], ls="none", marker="o", ms=4,
                     color=colour, capsize=2, label=c.label)
    ax.set_xlabel("θ: angle of the pixel's chief ray from the axis (degrees)")
    ax.set_ylabel("E(θ) / E(0)")
    ax.set_ylim(0, 1.05)
    ax.set_xlim(0, None)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8.5, loc="lower left")
    formula_box(ax, "camera equation: E = π L T / (4 N²) · cos⁴θ\n(rectilinear lens, flat pupil)\n"
                    "equidistant fisheye (r = f θ), pupil facing\nthe field: E(θ) / E(0) = sin θ / θ", loc="upper right", fontsize=9.5)
    tol = rows[0].tolerance
    ax2.axhspan(-tol, tol, color="0.85", alpha=0.6, lw=0, label=f"tolerance ±{tol:g}")
    ax2.axhline(0.0, color="0.4", lw=0.8)
    ax2.set_xlabel("θ (degrees)")
    ax2.set_ylabel("measured − predicted")
    ax2.set_ylim(-2 * tol, 2 * tol)
    ax2.grid(True, alpha=0.3)
    ax2.legend(fontsize=8, loc="upper left")
    ax2.set_title("error bars: standard error of each ring's mean", fontsize=9.5)
    fov = cameras[0].loaded.camera.fov_deg()[0]
    fig.suptitle(f"Natural vignetting: one sensor behind a {fov:.0f}° pinhole and a fisheye, measured on a flat field", fontsize=14)
    return fig
