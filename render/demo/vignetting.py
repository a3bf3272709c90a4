"""``render demo vignetting``: natural vignetting, the cos^4 law, measured on a flat field.

The lecture: the irradiance a lens delivers to the sensor falls off away
from the axis. For a rectilinear lens (a pinhole, a thin lens) whose pupil
is a flat disk it is the camera equation's ``cos^4(theta)``, ``theta`` the
angle of the pixel's chief ray from the axis: the pupil seen obliquely
(``cos``), the longer way to the sensor (``cos^2``), the pixel seen
obliquely (``cos``). A fisheye maps angle to radius otherwise
(``r = f theta`` for the equidistant one); its pupil turns to face the
field, and the same energy balance gives ``sin(theta) / theta``
(:mod:`render.sensor.photometry`).

The demo renders a flat field (``scenes/flat_field.toml``: the same
radiance from every direction) through the config's wide pinhole camera
and its sensor, and through an equidistant fisheye of
``[demo] fisheye_image_circle_deg`` on the same sensor; a living room
(``[demo] picture_scene``) shows what the fall-off does to a photograph.

**What is measured.** The raw mosaic of each flat field (DN, black level
subtracted), every pixel divided by the on-axis value ``E(0)`` of its own
colour; the mean of that over the pixels in each ``bin_deg`` ring of
``theta`` beyond ``reference_deg``. ``E(0)`` is the mean of the colour's
pixels within ``reference_deg`` of the axis over the law's mean there (1.5 %
below 1 for cos^4 within 10 degrees): a big disk keeps the reference's noise
small, and every ring's prediction is divided alike. ``theta`` of a pixel is the camera's
geometry: ``atan |K^-1 (u, v, 1)|`` for the pinhole, ``|K^-1 (u, v, 1)|``
itself for the equidistant fisheye. Shot noise, read noise, PRNU and DSNU,
quantisation: the raw file is what a camera would write.

**Predicted.** ``cos^4(theta)`` (pinhole) and ``sin(theta) / theta`` (fisheye),
written out here, averaged over the same pixels and normalised the same way.

**Tolerance** (:data:`TOLERANCE`, in units of the on-axis illumination).
Each ring's mean has the scatter of its pixels over their number: shot
noise (0.9 % of the signal on the axis at the shipped exposure, 12 000
electrons in green, 2.6 % where the light has fallen to a tenth), 1 %
PRNU, read noise and quantisation, about 1.5 % per pixel in all; the
on-axis reference adds its own error to every ring alike. The demo prints
the largest combined standard error it met: 3.6e-4 at the shipped size,
about 5e-4 at ``--quick`` (480 x 320, rings of 5 degrees). The tolerance,
0.003, is six times that; the largest error seen is 0.001.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated, Optional

import numpy as np
from pydantic import Field

from .base import Outcome, PictureCfg, Row, picture_problems, picture_variant, raise_problems, render_all
from .plot import ACCENT, formula_box, new_figure, show_picture

NAME = "vignetting"
CONCEPT = "natural vignetting: the cos^4 fall-off (and a fisheye's sin(theta)/theta) on a flat field"
#: |measured - predicted| relative illumination accepted (fraction of the on-axis value; module docstring)
TOLERANCE = 0.003
#: the on-axis signal must stay in this share of the full well (not saturated, not dominated by read noise)
SIGNAL_RANGE = (0.2, 0.9)
#: fewest pixels in a bin that enters the table
MIN_BIN_PIXELS = 200


class Cfg(PictureCfg):
    """``[demo]`` of ``render demo vignetting`` (and the photograph's keys, :class:`~render.demo.base.PictureCfg`)."""

    #: width of the rings of theta the fall-off is averaged over (degrees)
    bin_deg: Annotated[float, Field(gt=0, le=15)] = 2.5
    #: pixels within this angle of the axis are the on-axis reference (degrees)
    reference_deg: Annotated[float, Field(gt=0, le=30)] = 10.0
    #: a second camera: an equidistant fisheye whose image circle of this many degrees fits the picture's height (none: no fisheye)
    fisheye_image_circle_deg: Optional[Annotated[float, Field(gt=0, le=270)]] = 180.0


@dataclass
class Camera:
    label: str
    law: str              # "cos4" or "fisheye"
    loaded: object
    picture: Optional[object]


def theta_map(cam) -> np.ndarray:
    """Angle (radians) of each pixel's chief ray from the axis, (H, W): the camera's geometry."""
    from ..camera.intrinsics import pixel_to_normalised

    u = np.arange(cam.width, dtype=np.float64)[None, :]
    v = np.arange(cam.height, dtype=np.float64)[:, None]
    x, y = pixel_to_normalised(u, v, np.asarray(cam.K, np.float64))
    r = np.hypot(x, y)
    if cam.model == "fisheye":
        return r  # equidistant (k1..k4 = 0): theta_d = theta
    return np.arctan(r)


def law(name: str, theta: np.ndarray) -> np.ndarray:
    """The textbook fall-off: ``cos^4(theta)``, or ``sin(theta) / theta`` for the equidistant fisheye."""
    if name == "cos4":
        return np.cos(theta) ** 4
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(theta > 1e-9, np.sin(theta) / np.where(theta > 1e-9, theta, 1.0), 1.0)


def _flat_radiance(scene) -> Optional[list]:
    """The flat field's radiance, if the scene is one (no objects, one constant light)."""
    if scene is None or scene.objects or len(scene.lights) != 1 or scene.lights[0].type != "constant":
        return None
    return scene.lights[0].radiance


def prepare(ctx) -> list[Camera]:
    cfg, loaded = ctx.cfg, ctx.loaded
    cam, sensor = loaded.camera, loaded.cfg.sensor
    problems = list(picture_problems(cfg))
    if cam.model != "pinhole":
        problems.append(f"camera.model: the cos^4 law is a rectilinear lens's: the vignetting demo needs a pinhole camera (got {cam.model!r})")
    if cam.has_distortion:
        problems.append("camera.distortion: the demo compares with cos^4 of an undistorted lens (all coefficients 0)")
    if sensor is None:
        problems.append("sensor: the fall-off is the sensor's (the camera equation): the vignetting demo needs a [sensor] table")
    else:
        if not sensor.vignetting.natural:
            problems.append("sensor.vignetting.natural: must be true: the natural fall-off is what the demo measures")
        if sensor.vignetting.relative_illumination:
            problems.append("sensor.vignetting.relative_illumination: must be empty: the demo measures the natural fall-off alone")
    radiance = _flat_radiance(loaded.scene)
    if radiance is None:
        problems.append("scene.file: the vignetting demo measures on a flat field: a scene of one constant light and no objects "
                        "(scenes/flat_field.toml)")
    raise_problems(problems, ctx)

    # the exposure: the on-axis signal must be well inside the sensor's range
    from ..sensor.channels import channels_for
    from ..sensor.model import photon_rates

    rate = photon_rates(np.full((cam.height, cam.width, 3), radiance, np.float32), cam, sensor, channels_for(loaded.cfg))[0]
    if sensor.exposure_s != "auto":
        electrons = float(np.max(rate)) * sensor.quantum_efficiency * float(sensor.exposure_s)
        lo, hi = SIGNAL_RANGE
        if not lo * sensor.full_well_e <= electrons <= hi * sensor.full_well_e:
            problems.append(f"sensor.exposure_s: puts {electrons:.4g} electrons in an on-axis pixel, {electrons / sensor.full_well_e:.0%} of the full well: "
                            f"the fall-off is measured between {lo:.0%} and {hi:.0%} of it (not clipped, not lost in the read noise)")
    fov_h, fov_v = cam.fov_deg()
    if max(fov_h, fov_v) < 4 * cfg.bin_deg:
        problems.append(f"camera.fov_deg: a {fov_h:.3g} degree field shows too little fall-off for {cfg.bin_deg:g} degree bins")
    raise_problems(problems, ctx)
    cameras = [Camera("pinhole", "cos4", loaded, picture_variant(ctx) if cfg.picture_scene is not None else None)]
    if cfg.fisheye_image_circle_deg is not None:
        circle = cfg.fisheye_image_circle_deg
        f_px = (min(cam.width, cam.height) / 2.0 - 1.0) / math.radians(circle / 2.0)

        def to_fisheye(raw):
            c = raw["camera"]
            for k in ("fx", "fy", "cx", "cy", "skew", "focal_length_mm", "sensor_width_mm", "fov_deg", "distortion", "lens"):
                c.pop(k, None)
            c.update(model="fisheye", fx=f_px, image_circle_deg=circle)

        keys = {"camera.image_circle_deg": "demo.fisheye_image_circle_deg", "camera.fx": "demo.fisheye_image_circle_deg"}
        fisheye = ctx.variant(edit=to_fisheye, keys=keys)
        picture = picture_variant(ctx, edit=to_fisheye, keys=keys) if cfg.picture_scene is not None else None
        cameras.append(Camera(f"equidistant fisheye, {circle:g}° circle", "fisheye", fisheye, picture))
    return cameras


def _channel_masks(pattern: str, H: int, W: int) -> list[np.ndarray]:
    """One boolean mask per distinct colour of the 2 x 2 CFA ``pattern`` (one mask for "none")."""
    if pattern == "none":
        return [np.ones((H, W), bool)]
    out = []
    for colour in sorted(set(pattern)):
        m = np.zeros((H, W), bool)
        for k, c in enumerate(pattern):
            if c == colour:
                m[k // 2::2, k % 2::2] = True
        out.append(m)
    return out


def measure(camera: Camera, frame, cfg: Cfg) -> dict:
    """Binned relative illumination of one flat field: measured, predicted, standard error, pixel counts."""
    cam = camera.loaded.camera
    s = frame.sensor
    raw = frame.raw.astype(np.float64) - s.black_level_dn
    theta = theta_map(cam)
    valid = np.ones_like(theta, bool)
    if cam.model == "fisheye":
        valid = theta <= math.radians(cam.image_circle_deg) / 2.0
    pred_map = law(camera.law, theta)
    ref = valid & (theta <= math.radians(cfg.reference_deg))
    rel = np.full_like(raw, np.nan)
    pred = np.full_like(raw, np.nan)
    for m in _channel_masks(s.pattern, cam.height, cam.width):
        # E(0) of this colour: the mean over the reference disk, over the law's own mean there
        r = m & ref
        rel[m] = raw[m] / raw[r].mean() * pred_map[r].mean()
        pred[m] = pred_map[m]
    t_max = float(theta[valid].max())
    if cam.model == "fisheye":
        t_max = min(t_max, math.radians(cam.image_circle_deg) / 2.0)
    # rings beyond the on-axis reference (within it the measurement is 1 by construction)
    edges = np.arange(cfg.reference_deg, math.degrees(t_max) + 1e-9, cfg.bin_deg)
    deg = np.degrees(theta)
    out = {"centre_deg": [], "measured": [], "predicted": [], "stderr": [], "count": []}
    ref_sd = float(np.nanstd(rel[ref]) / math.sqrt(ref.sum()))
    for a, b in zip(edges[:-1], edges[1:]):
        sel = valid & (deg >= a) & (deg < b)
        n = int(sel.sum())
        if n < MIN_BIN_PIXELS:
            continue
        out["centre_deg"].append(float(np.degrees(theta[sel]).mean()))
        out["measured"].append(float(rel[sel].mean()))
        out["predicted"].append(float(pred[sel].mean()))
        out["stderr"].append(float(math.hypot(rel[sel].std() / math.sqrt(n), ref_sd * float(pred[sel].mean()))))
        out["count"].append(n)
    out["flat_radiance_spread"] = float(np.ptp(frame.radiance) / max(float(np.mean(frame.radiance)), 1e-30))
    return {k: (np.array(v) if isinstance(v, list) else v) for k, v in out.items()}


def run(ctx, cameras: list[Camera], progress=None) -> Outcome:
    flats = [c.loaded for c in cameras]
    pictures = [c.picture for c in cameras if c.picture is not None]
    total = len(flats) + len(pictures)
    frames = render_all(flats, progress, total=total)
    photos = render_all(pictures, progress, first_index=len(flats), done_before=len(flats), total=total) if pictures else []
    results = [measure(c, f, ctx.cfg) for c, f in zip(cameras, frames)]
    rows = []
    for c, m in zip(cameras, results):
        what = "cos^4" if c.law == "cos4" else "sin(theta)/theta"
        for t, meas, p in zip(m["centre_deg"], m["measured"], m["predicted"]):
            rows.append(Row(f"relative illumination at {t:.2f} deg, {c.label} ({what})", float(p), float(meas), "fraction of on-axis", TOLERANCE))
    fig = vignetting_figure(ctx, cameras, frames, photos, results, rows)
    parts = []
    for c, m in zip(cameras, results):
        k = int(np.argmax(m["centre_deg"]))
        parts.append(f"{c.label}: at {m['centre_deg'][k]:.1f} deg predicted {m['predicted'][k]:.4f}, measured {m['measured'][k]:.4f}")
    worst = max(abs(r.error) for r in rows)
    se = max(float(m["stderr"].max()) for m in results)
    line = (f"E(theta)/E(0) = cos^4 theta on a flat field: {'; '.join(parts)}; largest error over {len(rows)} rings "
            f"{worst:.4f} (tolerance {TOLERANCE:g}; largest standard error {se:.1e})")
    return Outcome(rows, fig, line)


# ------------------------------------------------------------------ the figure
def vignetting_figure(ctx, cameras, frames, photos, results, rows):
    """Photographs and flat fields through both lenses; relative illumination against theta; the residuals."""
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
