"""``render demo flare``: lens flare, the ghosts of a bright point light moving as the light crosses the frame.

The lecture: every glass surface of a lens reflects a few per cent of the
light (bare glass, Fresnel); light reflected twice, at surface ``j`` back
towards the object and at surface ``i < j`` towards the image again, forms
a *ghost* image of a bright source, one per surface pair, defocused and
displaced: its centre lies on the line from the axis through the source's
image, at a multiple of the image height set by the pair (negative for most
pairs: across the axis, opposite the source). The demo renders a point
light alone (``scenes/demos/flare_light.toml``) through the uncoated double
Gauss with the ghost pass on (``[camera.lens] ghosts = true``,
docs/lenses.md "Ghosts and flare"), the camera turned so that the light
sits at each of ``[demo] fields_deg`` to the left of the axis: its image
moves right, the ghosts move along the same line.

**Measured.** The centroid (pixels) of the brightest ghost, rendered alone
by the same ghost pass (one surface pair), at each field angle.
**Predicted.** The paraxial ABCD analysis of that pair
(:func:`render.camera.lens.ghosts.paraxial_centre_mm`): the rays of the
light over the first vertex plane traced paraxially along the path, kept
where they pass every clear aperture, the centre of where they land.
**Tolerance** 2 px,
the acceptance of issue 27 (the lens's aberrations over the ghost's beam
shift its centroid by up to about a pixel at 5 deg and f/8, growing with the
field: 2.6 px at 6 deg and f/5.6, ``tests/engine/test_ghosts.py``).
"""

from __future__ import annotations

import math
from typing import Annotated

import numpy as np
from pydantic import Field

from .base import DemoCfg, Outcome, Row, raise_problems
from .plot import formula_box, new_figure

NAME = "flare"
CONCEPT = "lens flare: the ghosts of a bright light (two reflections inside a real lens) move across the frame as it does"
#: |measured - predicted| ghost centre accepted (pixels; module docstring)
TOLERANCE_PX = 2.0
#: decades of radiance the log display spans below the brightest ghost
DISPLAY_DECADES = 3.5


class Cfg(DemoCfg):
    """``[demo]`` of ``render demo flare``."""

    #: where the light sits, degrees right of the axis (negative: left; the camera turns the other way by as much)
    fields_deg: Annotated[list[Annotated[float, Field(ge=-30, le=30)]], Field(min_length=1, max_length=8)] = [-5.0, -2.5, 0.0, 2.5, 5.0]


def prepare(ctx):
    loaded = ctx.loaded
    problems = []
    if loaded.camera.model != "lens" or not loaded.camera.ghost_rays:
        problems.append("camera.lens.ghosts: the flare demo needs a real lens (model = 'lens') with ghosts = true")
    lights = [light for light in (loaded.scene.lights if loaded.scene is not None else []) if light.type == "point"]
    if len(lights) != 1:
        problems.append("scene.file: the flare demo needs a scene with exactly one point light")
    raise_problems(problems, ctx)
    light = np.asarray(lights[0].position, float)
    centre = np.asarray(ctx.raw["camera"].get("position", [0.0, 0.0, 0.0]), float)
    ahead = light - centre
    variants = []
    for k, field in enumerate(ctx.cfg.fields_deg):
        t = math.radians(field)
        # turn the camera about world +y so that the light sits at the field angle, right of the axis when positive
        c, s = math.cos(t), math.sin(t)
        look = centre + np.array([ahead[0] * c + ahead[2] * s, ahead[1], -ahead[0] * s + ahead[2] * c])
        variants.append(ctx.variant({"camera.look_at": [float(v) for v in look]}, keys={"camera.look_at": f"demo.fields_deg[{k}]"}))
    return variants, light


def _shown_pairs(loaded):
    """The brightest ghost (paraxial ranking), and the brightest one that lies across the axis from the light's image."""
    from ..camera.lens import ghosts as G

    table = G.ghost_table(loaded.camera.lens_system, loaded.camera.lens_films)
    across = next((g for g in table if g.height_ratio < 0), None)
    return [table[0]] + ([across] if across is not None and across is not table[0] else [])


def run(ctx, plan, progress=None) -> Outcome:
    from ..camera.lens.ghosts import lens_point, paraxial_centre_mm
    from ..frame import FramePipeline
    from ..seeds import FrameSeeds

    variants, light = plan
    shown = _shown_pairs(variants[0])
    system = variants[0].camera.lens_system
    pipeline = FramePipeline(variants[0])
    frames, rows = [], []
    for k, loaded in enumerate(variants):
        frames.append(pipeline.frame(loaded, k))
        engine = pipeline.engine
        engine.set_camera(loaded.camera)
        field = ctx.cfg.fields_deg[k]
        light_mm = lens_point(loaded.camera, light)
        for ghost in shown:
            alone = engine.ghosts(FrameSeeds(loaded.cfg.seed, k).ghost_rng(), pairs=[ghost.pair], direct=False)[..., 1].astype(np.float64)
            centre = paraxial_centre_mm(system, ghost.pair, light_mm)
            predicted_u = system.cx - centre[0] / system.pixel_pitch_mm if centre is not None else float("nan")
            u = np.arange(alone.shape[1])[None, :]
            measured_u = float((alone * u).sum() / alone.sum()) if alone.sum() > 0 else float("nan")
            rows.append(Row(f"centre of the ghost of surfaces {ghost.pair[0] + 1} and {ghost.pair[1] + 1}, light {field:+g} deg off the axis",
                            predicted_u, measured_u, "px", TOLERANCE_PX))
        if progress:
            progress(k + 1, len(variants))
    fig = _figure(ctx, frames, rows, shown)
    worst = max(abs(r.error) for r in rows)
    names = " and ".join(f"surfaces {g.pair[0] + 1}-{g.pair[1] + 1} ({g.height_ratio:+.2f} x the image height)" for g in shown)
    line = (f"ghosts of {names}: rendered centres within {worst:.2f} px of the paraxial ABCD prediction over {len(variants)} "
            f"field angles (tolerance {TOLERANCE_PX:g} px)")
    white = _white(frames)
    pictures = [_log_picture(f.radiance, white) for f in frames]
    captions = [f"light {field:+g} deg off the axis" for field in ctx.cfg.fields_deg]
    return Outcome(rows, fig, line, animation=(pictures, captions, 600))


def _white(frames) -> float:
    """The display's top: the brightest pixel outside the light's own image (its ghosts), over every frame."""
    tops = []
    for f in frames:
        g = f.radiance[..., 1].astype(np.float64)
        v, u = np.unravel_index(g.argmax(), g.shape)
        g = g.copy()
        g[max(v - 3, 0):v + 4, max(u - 3, 0):u + 4] = 0.0
        tops.append(g.max())
    return max(max(tops), 1e-30)


def _log_picture(radiance, white) -> np.ndarray:
    """(H, W, 3) uint8: log10 of the radiance over ``DISPLAY_DECADES`` decades up to ``white`` (ghosts span decades)."""
    x = np.log10(np.maximum(radiance.astype(np.float64) / white, 1e-30)) / DISPLAY_DECADES + 1.0
    return (np.clip(x, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)


def _figure(ctx, frames, rows, shown):
    white = _white(frames)
    n = len(frames)
    fig = new_figure((3.2 * n, 3.4))
    axes = np.atleast_1d(fig.subplots(1, n))
    colours = ["tab:cyan", "tab:orange"]
    for k, (ax, frame, field) in enumerate(zip(axes, frames, ctx.cfg.fields_deg)):
        ax.imshow(_log_picture(frame.radiance, white), interpolation="nearest")
        for row, colour in zip(rows[k * len(shown):(k + 1) * len(shown)], colours):
            ax.axvline(row.predicted, color=colour, lw=0.7, ls="--")
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title(f"light {field:+g} deg off the axis", fontsize=9)
    names = ", ".join(f"{c.split(':')[1]} surfaces {g.pair[0] + 1}-{g.pair[1] + 1}" for g, c in zip(shown, colours))
    fig.suptitle(f"Ghosts of a point light through the uncoated double Gauss at f/{frames[0].metadata['camera']['lens']['f_number']:g} "
                 f"(log scale, {DISPLAY_DECADES:g} decades); dashed: paraxial centre of the ghost of {names}", fontsize=10)
    formula_box(axes[0], "ghost (i, j): reflect at j, then at i\ncentre: the pair's paraxial ABCD trace", loc="lower left", fontsize=7)
    return fig
