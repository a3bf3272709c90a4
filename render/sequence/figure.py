"""Pictures of a rendered sequence: a frame's flow (the image, its forward flow on the colour wheel, the occlusion, the
wheel), and a strip of frames.

``flow_figure(folder, k, path)`` reads frame ``k`` of a rendered sequence
folder (``frames/<stem>.png`` and ``.exr``) and writes a PNG of four panels
side by side (matplotlib, Agg); ``frame_strip(folder, frames, path)`` puts
the PNGs of some frames side by side, each titled with its instant.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..dataset.plan import stem
from ..io.atomic import atomic_path
from .formats import flow_colours


def _wheel(size: int = 101, max_px: float = 1.0) -> np.ndarray:
    """The colour wheel itself: flow (u, v) = the offset from the centre, out to ``max_px`` at the rim."""
    v, u = (np.mgrid[0:size, 0:size] - (size - 1) / 2) / ((size - 1) / 2) * max_px
    disk = np.hypot(u, v) <= max_px
    return flow_colours(np.stack([np.where(disk, u, np.nan), np.where(disk, v, np.nan)], axis=-1), max_px)


def flow_figure(folder: str | Path, index: int, path: str | Path) -> None:
    """Write the four-panel picture of frame ``index``'s forward flow to ``path`` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import OpenEXR
    from PIL import Image

    folder = Path(folder)
    image = np.asarray(Image.open(folder / "frames" / f"{stem(index)}.png").convert("RGB"))
    with OpenEXR.File(str(folder / "frames" / f"{stem(index)}.exr"), separate_channels=True) as f:
        ch = {name: np.array(c.pixels) for name, c in f.channels().items()}
    flow = np.stack([ch["flow_fw.X"], ch["flow_fw.Y"]], axis=-1)
    top = float(np.nanmax(np.hypot(flow[..., 0], flow[..., 1]))) if np.any(np.isfinite(flow)) else 1.0
    fig, axes = plt.subplots(1, 4, figsize=(13, 3.0), gridspec_kw={"width_ratios": [4, 4, 4, 3]})
    panels = [(image, f"frame {index}"), (flow_colours(flow, top), f"forward flow (up to {top:.1f} px)"),
              (ch["occlusion_fw"], "occluded or leaving (white)"), (_wheel(max_px=top), f"colour wheel, rim = {top:.1f} px")]
    for ax, (picture, title) in zip(axes, panels):
        ax.imshow(picture, cmap="gray" if picture.ndim == 2 else None, vmin=0, vmax=1 if picture.ndim == 2 else None)
        ax.set_title(title, fontsize=9)
        ax.set_xticks([])
        ax.set_yticks([])
    _save(fig, path)


def frame_strip(folder: str | Path, frames: list[int], path: str | Path) -> None:
    """Write the PNGs of ``frames`` of a rendered sequence side by side to ``path`` (PNG), each titled ``t = <time_s> s``."""
    import json

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from PIL import Image

    folder = Path(folder)
    fig, axes = plt.subplots(1, len(frames), figsize=(2.2 * len(frames), 2.0), squeeze=False)
    for ax, index in zip(axes[0], frames):
        time_s = json.loads((folder / "frames" / f"{stem(index)}.json").read_text())["sequence"]["time_s"]
        ax.imshow(np.asarray(Image.open(folder / "frames" / f"{stem(index)}.png").convert("RGB")))
        ax.set_title(f"frame {index}, t = {time_s:.3f} s", fontsize=8)
        ax.set_xticks([])
        ax.set_yticks([])
    _save(fig, path)


def _save(fig, path: str | Path) -> None:
    """Lay out ``fig``, write it to ``path`` as a 100 dpi PNG (atomically) and close it."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=100, format="png")
    plt.close(fig)
