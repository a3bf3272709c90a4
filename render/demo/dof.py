"""``render demo dof``: depth of field, as ``render dof`` measures it (:mod:`render.dof`).

The demo renders ``configs/demos/dof.toml`` (the sweep of
``configs/dof_demo.toml``: a 50 mm lens at four f-numbers and three focus
distances, eight glowing disks from 0.6 to 8 m) with :func:`render.dof.run_dof`,
which writes its own four files (``contact_sheet.png``,
``blur_vs_depth.png``, ``dof_table.csv``, ``focus_pull.gif``) into the same
folder, and adds the demo's: ``figure.png`` (blur against depth with the
formula), ``measured.csv`` (one row per disk and lens setting) and
``animation.gif`` (the focus pull).

**Measured**: each disk's blur-circle diameter from the second moments of
its light (:mod:`render.dof.measure`). **Predicted**: the thin lens,
``c = (f/N) fx |1/z - 1/s_o|`` pixels with ``fx = s_i / pitch``.

**Tolerance**, as ``render dof``'s acceptance and its tests state it: within
5 % where the prediction is at least 2 px (the Monte Carlo noise of a
second moment at the shipped sample counts is about 1 % rms at 2-3 px, the
pixel sampling of a disk on the box filter biases it by < 0.5 %), and
within 1.5 px where it is less (a target near focus is its own sharp disk
of a few pixels, whose pixel-sampling residual reaches about 0.6 px). A
disk whose blur spills out of its measuring window has no measurement and
no row.
"""

from __future__ import annotations

import math

from pydantic import ValidationError

from ..validation import validation_lines
from .base import DemoCfg, Outcome, Row, raise_problems

NAME = "dof"
CONCEPT = "depth of field: the thin-lens blur circle against depth, f-number and focus distance"
#: relative tolerance where the predicted blur is at least SHARP_PX, absolute (px) below
REL_TOLERANCE = 0.05
SHARP_PX = 2.0
NEAR_FOCUS_TOLERANCE_PX = 1.5


class Cfg(DemoCfg):
    """``[demo]`` of ``render demo dof``: only ``quick`` (the sweep is the config's ``[dof]`` table)."""


def prepare(ctx):
    from ..dof.config import DofCfg
    from ..dof.plan import config_problems
    from ..errors import ConfigError

    loaded = ctx.loaded
    table = loaded.cfg.dof
    if table is None:
        raise_problems(["dof: required for `render demo dof`: a [dof] table with f_numbers and focus_distances_m"], ctx)
    try:
        loaded.dof = DofCfg.model_validate(table)
    except ValidationError as e:
        raise ConfigError(validation_lines(ctx.path, e, prefix="dof"))
    raise_problems(config_problems(loaded, loaded.dof), ctx)
    return loaded


def run(ctx, loaded, progress=None) -> Outcome:
    from ..dof import run_dof
    from ..dof.run import FILES
    from ..dof.sheet import far_text
    from .plot import formula_box

    result = run_dof(loaded, ctx.out, progress=progress)
    rows, skipped = [], 0
    for r in result.rows:
        if not math.isfinite(r.measured_blur_px):
            skipped += 1
            continue
        tol = REL_TOLERANCE * r.predicted_blur_px if r.predicted_blur_px >= SHARP_PX else NEAR_FOCUS_TOLERANCE_PX
        rows.append(Row(f"blur circle of {r.target} at {r.depth_m:.3g} m, f/{r.f_number:g} focused at {r.focus_distance_m:g} m",
                        r.predicted_blur_px, r.measured_blur_px, "px", tol))
    fig = result.figures["blur_vs_depth"]
    f_mm = result.settings[0].camera.focal_length_m * 1e3
    fig.suptitle(f"Depth of field of a {f_mm:g} mm thin lens: blur of glowing disks against depth", fontsize=12)
    formula_box(fig.axes[0], "c = (f / N) · fx · |1/z − 1/s_o|  (px)\nfx = s_i / pitch, s_i = f s_o / (s_o − f)", loc="upper right", fontsize=8)
    big = [r for r in rows if r.predicted >= SHARP_PX]
    worst = max((abs(r.measured / r.predicted - 1.0) for r in big), default=float("nan"))
    line = (f"c = (f/N) fx |1/z - 1/s_o| over {len(result.settings)} lens settings x {len(result.rows) // max(len(result.settings), 1)} disks: "
            f"measured within {worst:.1%} of the thin lens where it predicts >= {SHARP_PX:g} px (tolerance {REL_TOLERANCE:.0%}), "
            f"within {max((abs(r.error) for r in rows if r.predicted < SHARP_PX), default=0.0):.2f} px nearer focus "
            f"(tolerance {NEAR_FOCUS_TOLERANCE_PX:g} px)" + (f"; {skipped} disks spill out of their windows, unmeasured" if skipped else ""))
    captions = [f"f/{s.f_number:g}  focus {s.focus_distance_m:.2f} m  sharp {s.near_m:.2f}-{far_text(s.far_m)} m" for s in result.pull_settings]
    files = {k: ctx.out / name for k, name in FILES.items()}
    return Outcome(rows, fig, line, animation=(result.pull_pictures, captions, loaded.dof.gif_frame_ms), files=files)
