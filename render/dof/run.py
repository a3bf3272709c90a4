"""``render dof``: render the sweep, measure every target, write the pictures and the table.

One :class:`~render.engine.core.Engine` (one loaded scene, one compiled
kernel: the lens is data, :mod:`render.engine.kernel`) renders every panel and
every frame of the focus pull: the lens changes through
:meth:`~render.engine.core.Engine.set_camera`, whose values are all
``dr.opaque``, so nothing recompiles.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Optional

import numpy as np

from .plan import Setting, depth_m, plan_focus_pull, plan_sweep, project_px, resolve_targets, source_diameter_px, window_half_px
from .table import DofRow

if TYPE_CHECKING:
    from ..config import LoadedConfig
    from ..engine.core import Engine
    from .plan import Target

#: output file names
FILES = {"contact_sheet": "contact_sheet.png", "blur_vs_depth": "blur_vs_depth.png",
         "table": "dof_table.csv", "focus_pull": "focus_pull.gif"}


@dataclass
class DofResult:
    """What :func:`run_dof` made.

    Attributes
    ----------
    rows : list of DofRow
        The table (also ``dof_table.csv``), panel by panel, targets in scene order.
    settings : list of Setting
        The panels, row-major: focus distances down, f-numbers across.
    radiance : list of ndarray (H, W, 3) float32
        Linear render of each panel, aligned with ``settings``.
    pictures : list of ndarray (H, W, 3) uint8
        The panels as shown on the contact sheet.
    pull_settings : list of Setting
        The focus pull's frames (before the GIF plays them back again).
    pull_pictures : list of ndarray (H, W, 3) uint8
    figures : dict of matplotlib.figure.Figure
        ``contact_sheet`` and ``blur_vs_depth``, as saved.
    files : dict of pathlib.Path
        Keys of :data:`FILES`.
    gif_frames : int
        Frames in ``focus_pull.gif``.
    timings_s : dict of float
    """

    rows: list
    settings: list
    radiance: list
    pictures: list
    pull_settings: list
    pull_pictures: list
    figures: dict
    files: dict
    gif_frames: int
    timings_s: dict = field(default_factory=dict)


def _render(engine: Engine, loaded: LoadedConfig, setting: Setting, spp: int | str) -> np.ndarray:
    """Radiance of one lens setting: ``spp`` samples per pixel, or as many as ``"auto"`` needs."""
    from ..seeds import FrameSeeds

    engine.set_camera(setting.camera)
    seeds = FrameSeeds(loaded.cfg.seed, setting.index)
    if spp == "auto":
        from ..auto_spp import render_auto

        return render_auto(engine, loaded.with_camera(setting.camera), seeds)[0]
    counts = engine.pass_counts(spp)
    return engine.radiance(counts, seeds.mitsuba(len(counts)))


def measure_panel(setting: Setting, radiance: np.ndarray, targets: list[Target]) -> list[DofRow]:
    """Table rows of one panel: every target's blur measured from ``radiance``."""
    from .measure import blur_diameter_px

    cam = setting.camera
    luma = radiance.sum(axis=2)  # every channel sees the same geometry
    halves = window_half_px(cam, targets)
    rows = []
    for t, half in zip(targets, halves):
        z = depth_m(cam, t.centre_w)
        d_src = source_diameter_px(cam, t)
        rows.append(DofRow(
            f_number=setting.f_number, focus_distance_m=setting.focus_distance_m, depth_m=z,
            predicted_blur_px=float(setting.predicted_blur_px(z)),
            measured_blur_px=blur_diameter_px(luma, project_px(cam, t.centre_w), half, d_src),
            target=t.name, source_diameter_px=d_src, coc_px=setting.coc_px,
            hyperfocal_m=setting.hyperfocal_m, near_m=setting.near_m, far_m=setting.far_m))
    return rows


def run_dof(loaded: LoadedConfig, out_dir: str | Path, progress: Optional[Callable[[int, int], None]] = None) -> DofResult:
    """Render a depth-of-field sweep and write its pictures and table.

    Parameters
    ----------
    loaded : render.config.LoadedConfig
        A config with a validated ``[dof]`` table (:func:`render.api.load_config`)
        and a ``thin_lens`` camera.
    out_dir : path-like
        Folder for :data:`FILES` (created; nothing is written before the
        config, every panel's lens and every target have been validated).
    progress : callable, optional
        ``progress(done, total)`` after each render (panels, then focus-pull frames).

    Returns
    -------
    DofResult

    """
    t_start = time.perf_counter()
    dof = loaded.dof
    settings = plan_sweep(loaded)
    pull = plan_focus_pull(loaded, first_index=len(settings))
    targets = resolve_targets(loaded)
    peak = max(max(t.radiance) for t in targets)
    total = len(settings) + len(pull)
    timings = {"plan": time.perf_counter() - t_start}

    from ..frame import open_engine
    from .display import display_rgb8

    t0 = time.perf_counter()
    engine = open_engine(loaded)
    timings["load"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    radiance, rows = [], []
    for k, s in enumerate(settings):
        radiance.append(_render(engine, loaded, s, loaded.cfg.render.spp))
        rows.extend(measure_panel(s, radiance[-1], targets))
        if progress:
            progress(k + 1, total)
    timings["render_sweep"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    pull_pictures = []
    for k, s in enumerate(pull):
        pull_pictures.append(display_rgb8(_render(engine, loaded, s, dof.gif_spp), peak))
        if progress:
            progress(len(settings) + k + 1, total)
    timings["render_focus_pull"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    from .gif import write_gif
    from .plot import blur_plot_figure
    from .sheet import contact_sheet_figure, far_text, save_png
    from .table import write_csv

    out_dir = Path(out_dir)
    files = {k: out_dir / name for k, name in FILES.items()}
    pictures = [display_rgb8(r, peak) for r in radiance]
    figures = {"contact_sheet": contact_sheet_figure(settings, pictures, dof.f_numbers, dof.focus_distances_m, targets),
               "blur_vs_depth": blur_plot_figure(settings, rows, dof.f_numbers, dof.focus_distances_m)}
    save_png(figures["contact_sheet"], files["contact_sheet"])
    save_png(figures["blur_vs_depth"], files["blur_vs_depth"])
    write_csv(files["table"], rows)
    captions = [f"f/{s.f_number:g}  focus {s.focus_distance_m:.2f} m  sharp {s.near_m:.2f}-{far_text(s.far_m)} m" for s in pull]
    n_gif = write_gif(files["focus_pull"], pull_pictures, captions, dof.gif_frame_ms)
    timings["write"] = time.perf_counter() - t0
    timings["total"] = time.perf_counter() - t_start
    return DofResult(rows, settings, radiance, pictures, pull, pull_pictures, figures, files, n_gif, timings)
