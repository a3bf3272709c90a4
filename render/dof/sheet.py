"""The contact sheet: f-number across, focus distance down, each panel captioned."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from ..io.atomic import atomic_path

if TYPE_CHECKING:
    import numpy as np
    from matplotlib.figure import Figure

    from .plan import Setting, Target

#: figure resolution: a panel is shown at its rendered size (one dot per pixel)
DPI = 100


def far_text(far_m: float) -> str:
    return "inf" if far_m == float("inf") else f"{far_m:.2f}"


def contact_sheet_figure(settings: list[Setting], pictures: list[np.ndarray], f_numbers: list[float], focus_distances_m: list[float],
                         targets: list[Target]) -> Figure:
    """Matplotlib figure of the sweep (not saved).

    Parameters
    ----------
    settings : list of render.dof.plan.Setting
        Row-major: ``focus_distances_m`` down, ``f_numbers`` across.
    pictures : list of ndarray (H, W, 3) uint8
        The display pictures, aligned with ``settings``.
    f_numbers, focus_distances_m : list of float
        The sweep's axes.
    targets : list of render.dof.plan.Target
        Their depths label the x axis of every panel, under each target.

    Returns
    -------
    matplotlib.figure.Figure
        One axes per panel, titled with its f-number and focus distance and
        captioned with its near/far limits and hyperfocal distance (metres).
    """
    from matplotlib.figure import Figure

    from .plan import depth_m, project_px

    rows, cols = len(focus_distances_m), len(f_numbers)
    h, w = pictures[0].shape[:2]
    fig = Figure(figsize=(cols * (w / DPI + 0.15) + 0.3, rows * (h / DPI + 0.55) + 0.5), dpi=DPI, layout="constrained",
                 facecolor="white")
    axes = fig.subplots(rows, cols, squeeze=False)
    for k, (s, pic) in enumerate(zip(settings, pictures)):
        ax = axes[k // cols][k % cols]
        ax.imshow(pic, interpolation="nearest")
        ax.set_xticks([project_px(s.camera, t.centre_w)[0] for t in targets],
                      [f"{depth_m(s.camera, t.centre_w):.3g}" for t in targets], fontsize=6.5, color="0.35")
        ax.tick_params(axis="x", length=2, pad=1)
        ax.set_yticks([])
        ax.set_title(f"f/{s.f_number:g}, focus {s.focus_distance_m:g} m", fontsize=9, pad=3)
        ax.set_xlabel(f"target depth (m); sharp {s.near_m:.2f} to {far_text(s.far_m)} m, hyperfocal {s.hyperfocal_m:.2f} m", fontsize=7.5, labelpad=2)
    s0 = settings[0]
    fig.suptitle(f"{s0.camera.focal_length_m * 1e3:g} mm thin lens: f-number across, focus distance down "
                 f"(sharp: blur circle <= {s0.coc_px:.3g} px = {s0.coc_m * 1e3:.3g} mm)", fontsize=10)
    return fig


def save_png(fig: Figure, path: str | Path) -> None:
    """Save a matplotlib figure as PNG, atomically."""
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=fig.dpi)
