"""The look every demonstration's figure shares: pictures, formula boxes, colours.

Figures are :class:`matplotlib.figure.Figure` objects (no pyplot, no
display), sized for a slide: 13.3 x 7.5 inches at 120 dpi by default.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

#: a slide (16:9) at 120 dpi: 1600 x 900 pixels
SLIDE_IN = (13.33, 7.5)
DPI = 120
#: predicted in black lines, measured in orange markers, everywhere
PREDICTED_STYLE = {"color": "0.15", "lw": 1.6}
MEASURED_STYLE = {"color": "#e66101", "marker": "o", "ls": "none", "ms": 7, "mfc": "none", "mew": 2.0}
ACCENT = ["#e66101", "#5e3c99", "#1b7837", "#b2182b", "#2166ac"]


def new_figure(size_in: tuple[float, float] = SLIDE_IN) -> Figure:
    from matplotlib.figure import Figure

    return Figure(figsize=size_in, dpi=DPI, layout="constrained", facecolor="white")


def show_picture(ax: Axes, picture: np.ndarray, title: str, fontsize: float = 11) -> None:
    """A rendered picture (H, W, 3) uint8 in ``ax``, pixel-exact axes, no ticks."""
    h, w = picture.shape[:2]
    ax.imshow(picture, interpolation="lanczos" if w > 600 else "antialiased", extent=(-0.5, w - 0.5, h - 0.5, -0.5))
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_title(title, fontsize=fontsize)


def formula_box(ax: Axes, text: str, loc: str = "upper right", fontsize: float = 11) -> None:
    """The formula a demonstration checks, in a framed box inside ``ax``."""
    from matplotlib.offsetbox import AnchoredText

    box = AnchoredText(text, loc=loc, prop={"fontsize": fontsize}, frameon=True)
    box.patch.set_boxstyle("round,pad=0.4")
    box.patch.set_facecolor("#fffbe8")
    box.patch.set_edgecolor("0.6")
    ax.add_artist(box)


def save_png(fig: Figure, path) -> None:
    """Save a figure as PNG, atomically (:func:`render.dof.sheet.save_png`)."""
    from ..dof.sheet import save_png as _save

    _save(fig, path)


def display(radiance: np.ndarray, white: float) -> np.ndarray:
    """8-bit sRGB of a linear render, ``white`` mapped to 1 (and clipped above)."""
    from ..isp.encode import srgb_8bit

    return srgb_8bit(np.clip(np.asarray(radiance, np.float64) / white, 0.0, 1.0))


def footprints(scene):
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


def ray_reach(origin: np.ndarray, d: np.ndarray, walls: list, far: float = 50.0) -> float:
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

    for kind, data, name in footprints(scene):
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
