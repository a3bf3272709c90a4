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
