"""``render demo aliasing``: point sampling aliases an infinite checkerboard; pixel area and optical blur remove it.

The lecture: a picture samples the image on the sensor once per pixel. A
pattern finer than two pixels per period (beyond the Nyquist frequency,
1/2 cycle per pixel) cannot be represented: sampled at points it comes
back as a false, coarser pattern (aliasing, moiré). A pixel that integrates
the light over its area filters the image by ``sinc(f p)`` first (``p``
the pitch), an optical blur by the lens's transfer function (here a
Gaussian PSF standing in for diffraction, ``exp(-2 pi^2 sigma^2 f^2)``),
and what they remove never aliases. Downsampling a picture is sampling it
again: picking every ``m``-th pixel is point sampling, and needs a blur
first.

**The pictures.** A camera 1.6 m above an endless checkerboard
(``scenes/demos/checker_plane.toml``, squares ``s``) looks level at the
horizon. The config's camera is rendered at ``[demo] oversampling`` ``m``
times its resolution, one sample per fine pixel (Mitsuba's box filter,
each sample uniform in its fine pixel), twice with independent seeds; each
pixel of the picture is then an ``m x m`` block of fine samples, and

* *point sampling*: the block's middle sample, a point within
  ``1/(2m)`` px of the pixel centre (Mitsuba cannot put a sample exactly on
  the centre: its samplers jitter within the pixel; this is also exactly
  *downsampling the fine picture by picking*);
* *pixel area*: the block's mean: ``m^2`` stratified samples of the pixel's
  square, the estimator of the renderer's box filter;
* *optical blur + pixel area*: the fine picture convolved with a Gaussian
  of ``blur_sigma_px`` (in pixels of the picture) before the block mean;
* *downsampling after a blur*: the blurred fine picture, picked.

The board is lit by one directional light straight down and nothing else,
so every sample is exactly the reflectance of the point it hits, times
pi/pi: a fine picture holds two values only, and a picture made from it
has no Monte Carlo noise but what its own sampling makes.

**Predicted.** On the ground the board is ``sq(x / s) sq(z / s)`` (``sq``
a square wave of period 2, levels -1 and 1 about the mean), the sum of
plane waves ``(32 / (pi^4 n^2 k^2)) cos(2 pi (n phi_x +- k phi_z))`` over
odd ``n, k`` (their powers add up to 1, the contrast power ``(dL/2)^2``).
In the picture each wave has the local frequency ``n grad phi_x +- k grad
phi_z`` (cycles per pixel; ``phi = x / 2s`` through the camera's rays onto
the plane, :func:`phase_gradients`); a sampling multiplies its amplitude by
its transfer function ``T(f)`` (:func:`transfers`), so the pattern's power
in a region of the picture is ``sum P_nk T^2`` averaged over the region
(:func:`predicted_energy`). The *Nyquist distance* is where the board's
period along the picture's columns, the shortest, drops to two pixels:
``z_N = sqrt(fy h s)`` for a level camera ``h`` above the board (it is
found numerically for any pose). Beyond it every wave is above the Nyquist
frequency: all the pattern's power there is aliased, and a correct picture
would be flat grey.

**Measured.** The pattern's power in the region beyond the Nyquist
distance (from :data:`NYQUIST_MARGIN` rows past it to where the board's
fundamental reaches :data:`F_MAX` cycles per pixel), as the covariance of
the two independently seeded pictures about their means, over the
contrast power (the two levels of the fine samples): the covariance of
two renders has no Monte Carlo noise in expectation, which a picture's own
variance would carry. For point sampling this is the power of the pattern
that a sample ``1/(2m)`` off the centre reproduces, ``T = sinc(f/m)`` per
axis (a point exactly at the centre would give 1).

**The slanted edge.** The same board from straight above, the camera
turned so that one square edge crosses the picture at a slope of 1/12 (a
whole pixel every 12 rows, as ISO 12233 advises for the edge fit),
rendered by Mitsuba's box filter with ``edge_spp`` samples per pixel: the
ISO 12233 MTF of the edge (:func:`render.demo.aliasing_mtf.slanted_edge_mtf`)
against ``sinc(f)``, the MTF of a pixel's square.

**Tolerances.** Energies (:data:`TOLERANCE_ENERGY_REL` of the prediction,
at least :data:`TOLERANCE_ENERGY_ABS`): the prediction averages the waves'
powers as if their phases were random over the region; the region holds a
few thousand pixels over which the pattern's frequencies sweep through
several cycles per pixel, and what is left is the coincidence of waves
that alias onto the same frequency. Measured: within 5 % at ``--quick``
and shipped. The MTF (:data:`TOLERANCE_MTF`): the estimator is within
0.0024 of ``sinc(f)`` up to 0.75 cycles/px on an exactly box-filtered
synthetic edge (``tests/demo/test_aliasing.py``); the rendered edge adds
the Monte Carlo noise of its edge pixels (``edge_spp``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated, Optional

import numpy as np
from pydantic import Field, field_validator

from ..validation import FileName, PositiveFloat, Vec3
from .aliasing_mtf import box_transfer, gaussian_transfer, slanted_edge_mtf
from .base import DemoCfg, Outcome, Row, find_object, raise_problems, render_all
from .plot import ACCENT, MEASURED_STYLE, PREDICTED_STYLE, display, formula_box, new_figure, show_picture

NAME = "aliasing"
CONCEPT = "point sampling aliases an infinite checkerboard; pixel area and optical blur remove it; downsampling needs a blur first"
#: energies: relative tolerance on the prediction, and an absolute floor (fractions of the contrast power)
TOLERANCE_ENERGY_REL = 0.1
TOLERANCE_ENERGY_ABS = 0.003
#: MTF of the slanted edge against sinc(f)
TOLERANCE_MTF = 0.01
#: the frequencies (cycles per pixel) the MTF is compared at
MTF_FREQUENCIES = (0.125, 0.25, 0.375, 0.5, 0.75)
#: the region beyond the Nyquist distance starts this many rows past it and ends where the fundamental reaches F_MAX
NYQUIST_MARGIN = 1
F_MAX = 4.0
#: the fewest rows the region must have
MIN_ROWS = 6
#: odd harmonics 1..HARMONICS of each square wave enter the prediction (the rest carry < 0.5 % of the power)
HARMONICS = 127
#: the edge crosses a whole pixel every 12 rows (ISO 12233: a slant of a few degrees, whole phase cycles in the region)
EDGE_SLOPE = 1.0 / 12.0
#: the methods, in the order of the table
METHODS = ("point sampling", "pixel area", "optical blur + pixel area", "downsampling after a blur")


class Cfg(DemoCfg):
    """``[demo]`` of ``render demo aliasing``."""

    #: the board: a rectangle with a checkerboard colour lying in the plane y = 0
    board: str = "board"
    #: fine pixels per pixel along each axis: odd, so that one is centred on the pixel
    oversampling: Annotated[int, Field(ge=3, le=15)] = 5
    #: the optical blur: a Gaussian PSF of this standard deviation (pixels of the picture)
    blur_sigma_px: PositiveFloat = 0.6
    #: the slanted-edge target: a small rectangle of the same checkerboard (its middle line is the edge)
    edge_target: str = "edge_card"
    #: the slanted-edge picture: its size (pixels, square) and samples per pixel
    edge_size: Annotated[int, Field(ge=48, le=1024)] = 96
    edge_spp: Annotated[int, Field(ge=1, le=1 << 16)] = 256
    #: the photograph: a scene, a pose (the camera's intrinsics, rendered like the board)
    picture_scene: Optional[FileName] = None
    picture_position: Optional[Vec3] = None
    picture_look_at: Optional[Vec3] = None

    @field_validator("oversampling")
    @classmethod
    def _odd(cls, v):
        if v % 2 == 0:
            raise ValueError(f"must be odd, so that one fine pixel is centred on each pixel (got {v})")
        return v


@dataclass
class Plan:
    fine: object              # the fine config (m x the size)
    edge: object              # the slanted-edge config
    picture: Optional[object]
    square_m: float
    axes: np.ndarray          # (2, 3) the board's in-plane axes
    region: tuple             # rows (first, last) beyond the Nyquist distance
    nyquist_row: float
    nyquist_distance_m: float


def fine_values(m: int, W: int, H: int, K: np.ndarray) -> dict:
    """The intrinsics of a picture ``m`` times finer: pixel ``(i, j)`` of the picture is fine block ``[m i, m i + m)``."""
    return {"camera.width": m * W, "camera.height": m * H, "camera.fx": m * K[0, 0], "camera.fy": m * K[1, 1],
            "camera.cx": m * (K[0, 2] + 0.5) - 0.5, "camera.cy": m * (K[1, 2] + 0.5) - 0.5}


def ground_point(cam, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """World points ``(..., 3)`` where the rays of pixels ``(u, v)`` meet the plane y = 0 (NaN where they do not)."""
    Kinv = np.linalg.inv(cam.K)
    pix = np.stack([u, v, np.ones_like(u)], axis=-1)
    d = pix @ Kinv.T @ cam.R  # camera -> world: R^T d, written as a row product
    with np.errstate(divide="ignore", invalid="ignore"):  # rays parallel to the plane (the horizon) meet it nowhere
        lam = -cam.centre[1] / d[..., 1]
    lam = np.where(lam > 0, lam, np.nan)
    return cam.centre + lam[..., None] * d


def phase_gradients(cam, u: np.ndarray, v: np.ndarray, square_m: float, axes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Gradients (cycles per pixel, ``(..., 2)`` as d/du, d/dv) of the board's phases ``phi_a = (p . a) / 2s`` at pixels ``(u, v)``.

    ``axes`` : ``(2, 3)`` the board's two in-plane unit axes in the world
    (its squares' edges run along them); ``p`` the ground point of the pixel's ray.
    """
    h = 0.5
    du = (ground_point(cam, u + h, v) - ground_point(cam, u - h, v)) / (2 * h)
    dv = (ground_point(cam, u, v + h) - ground_point(cam, u, v - h)) / (2 * h)
    g = [np.stack([du @ a, dv @ a], axis=-1) / (2 * square_m) for a in axes]
    return g[0], g[1]


def transfers(method: str, m: int, sigma_px: float):
    """``T(fu, fv)`` of a sampling (amplitude, per wave; frequencies in cycles per pixel of the picture)."""
    if method == "point sampling":
        return lambda fu, fv: box_transfer(fu, 1.0 / m) * box_transfer(fv, 1.0 / m)
    if method == "pixel area":
        return lambda fu, fv: box_transfer(fu) * box_transfer(fv)
    if method == "optical blur + pixel area":
        return lambda fu, fv: gaussian_transfer(np.hypot(fu, fv), sigma_px) * box_transfer(fu) * box_transfer(fv)
    # the blur on the fine grid, then the fine pixel picked: its own 1/m box remains
    return lambda fu, fv: gaussian_transfer(np.hypot(fu, fv), sigma_px) * box_transfer(fu, 1.0 / m) * box_transfer(fv, 1.0 / m)


def predicted_energy(gx: np.ndarray, gz: np.ndarray, T) -> np.ndarray:
    """The board's power per pixel through a sampling of transfer ``T``: ``sum P_nk T^2(n gx +- k gz)``, odd n, k <= :data:`HARMONICS`.

    ``gx, gz`` : ``(N, 2)`` phase gradients; returns ``(N,)`` fractions of the contrast power.
    """
    n = np.arange(1, HARMONICS + 1, 2, dtype=np.float64)
    P = 32.0 / (np.pi ** 4 * n[:, None] ** 2 * n[None, :] ** 2)  # (n, k)
    out = np.zeros(len(gx))
    for i in range(len(gx)):
        for sign in (1.0, -1.0):
            fu = n[:, None] * gx[i, 0] + sign * n[None, :] * gz[i, 0]
            fv = n[:, None] * gx[i, 1] + sign * n[None, :] * gz[i, 1]
            out[i] += float((P * T(fu, fv) ** 2).sum())
    return out


def _board(scene, name, key="demo.board", tolerance_m=0.0):
    """``((object, square_m, in-plane axes (2, 3)), None)`` of a checkerboard lying face up on y = 0 (within ``tolerance_m``), or ``(None, problem)``."""
    obj, problem = find_object(scene, name, key)
    if problem:
        return None, problem
    tex = getattr(scene.material_of(obj), "color", None)
    n = obj.rotation_matrix() @ np.array([0.0, 0.0, 1.0])
    if obj.shape != "rectangle" or getattr(tex, "type", None) != "checkerboard" or abs(n[1] - 1.0) > 1e-9 or abs(obj.position[1]) > tolerance_m:
        return None, f"{key}: {name!r} must be a rectangle with a checkerboard colour lying face up in the plane y = 0"
    R = obj.rotation_matrix()
    return (obj, tex.square_m, np.stack([R[:, 0], R[:, 1]])), None


def nyquist(cam, square_m: float, axes: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per picture row at the centre column: the slowest and the fastest of the board's fundamental waves, and the ground distance.

    The fundamentals are ``grad phi_1 +- grad phi_2``; a wave is beyond the
    Nyquist frequency when either of its components exceeds 1/2 cycle per
    pixel, so the *slowest* is ``min over the two of max(|fu|, |fv|)``
    (cycles per pixel) and the fastest ``max of |f|``; distance in metres.
    """
    v = np.arange(cam.height, dtype=np.float64)
    u = np.full_like(v, cam.K[0, 2])
    g1, g2 = phase_gradients(cam, u, v, square_m, axes)
    waves = [g1 + g2, g1 - g2]
    slowest = np.minimum(*[np.abs(w).max(axis=1) for w in waves])
    fastest = np.maximum(*[np.hypot(w[:, 0], w[:, 1]) for w in waves])
    p = ground_point(cam, u, v)
    return slowest, fastest, np.linalg.norm((p - cam.centre)[:, [0, 2]], axis=1)


def prepare(ctx) -> Plan:
    cfg, loaded = ctx.cfg, ctx.loaded
    cam = loaded.camera
    problems = []
    if cam.model != "pinhole" or cam.has_distortion or abs(cam.K[0, 1]) > 1e-12:
        problems.append("camera.model: the aliasing demo needs an undistorted pinhole camera without skew")
    if loaded.scene is None:
        problems.append("scene.file: the aliasing demo needs a scene in our TOML format (its board), not Mitsuba XML")
    if loaded.cfg.sensor is not None:
        problems.append("sensor: the aliasing demo compares samplings of the clean radiance: remove the [sensor] table")
    if (cfg.picture_position is None) != (cfg.picture_look_at is None) or (cfg.picture_scene is None) != (cfg.picture_position is None):
        problems.append("demo.picture_look_at: give picture_scene, picture_position and picture_look_at together (or none)")
    raise_problems(problems, ctx)
    got, bad = _board(loaded.scene, cfg.board)
    if bad:
        raise_problems([bad], ctx)
    obj, square, axes = got
    if not cam.centre[1] > 0:
        raise_problems([f"camera.position: the camera must stand above the board (y = {cam.centre[1]:g} m)"], ctx)
    f, fastest, dist = nyquist(cam, square, axes)
    beyond = np.flatnonzero(np.isfinite(f) & (f >= 0.5))
    key = "camera.look_at" if "position" in ctx.raw.get("camera", {}) else "camera.R"
    if not len(beyond) or beyond.max() < NYQUIST_MARGIN:
        raise_problems([f"{key}: the board's squares are never finer than two pixels in this picture: there is no Nyquist distance "
                        "in view, nothing aliases (look towards the horizon, or make the squares smaller)"], ctx)
    ok = np.isfinite(f)
    # rows from the horizon downwards: the Nyquist row is the last one (nearest the camera) still at or above 0.5
    v_n = int(beyond.max())
    first = int(np.flatnonzero(ok & (fastest <= F_MAX)).min()) if np.any(ok & (fastest <= F_MAX)) else v_n
    last = v_n - NYQUIST_MARGIN
    if last - first + 1 < MIN_ROWS:
        raise_problems([f"{key}: only {max(0, last - first + 1)} picture rows lie beyond the Nyquist distance with the board's "
                        f"fundamental under {F_MAX:g} cycles per pixel (at least {MIN_ROWS}): a bigger picture, a longer focal "
                        "length or smaller squares"], ctx)
    m = cfg.oversampling
    fine = ctx.variant({**fine_values(m, cam.width, cam.height, cam.K), "render.spp": 1},
                       keys={"camera.width": "demo.oversampling", "camera.height": "demo.oversampling"})
    # the edge picture: straight down onto the middle of one edge of a square (the board's local x = 0 line,
    # half a square along it), turned so that the edge slants by EDGE_SLOPE
    card, bad = _board(loaded.scene, cfg.edge_target, "demo.edge_target", tolerance_m=0.01)
    if bad:
        raise_problems([bad], ctx)
    card_obj, card_square, card_axes = card
    theta = math.atan(EDGE_SLOPE)
    up = (math.sin(theta) * card_axes[0] + math.cos(theta) * card_axes[1]).tolist()
    target = np.asarray(card_obj.position, float) + card_square / 2.0 * card_axes[1]
    E = cfg.edge_size
    height = card_square * cam.fx / 80.0  # a square 80 px across at the picture's fx (whatever the edge picture's size)

    def to_edge(raw):
        c = raw["camera"]
        for k in ("R", "t", "fov_deg", "focal_length_mm", "sensor_width_mm"):
            c.pop(k, None)
        c.update({"position": (target + [0.0, height, 0.0]).tolist(), "look_at": target.tolist(), "up": up})

    edge = ctx.variant({"render.spp": cfg.edge_spp, "camera.width": E, "camera.height": E, "camera.fx": cam.fx, "camera.fy": cam.fx,
                        "camera.cx": (E - 1) / 2.0, "camera.cy": (E - 1) / 2.0}, edit=to_edge,
                       keys={"render.spp": "demo.edge_spp", "camera.width": "demo.edge_size", "camera.height": "demo.edge_size"})
    picture = None
    if cfg.picture_scene is not None:
        def to_picture(raw):
            raw["scene"] = {"file": cfg.picture_scene}
            c = raw["camera"]
            for k in ("R", "t"):
                c.pop(k, None)
            c["position"], c["look_at"] = list(cfg.picture_position), list(cfg.picture_look_at)

        picture = ctx.variant({**fine_values(m, cam.width, cam.height, cam.K), "render.spp": 1}, edit=to_picture,
                              keys={"scene.file": "demo.picture_scene", "camera.position": "demo.picture_position",
                                    "camera.look_at": "demo.picture_look_at"})
    f_n = f[v_n], f[v_n + 1] if v_n + 1 < len(f) else f[v_n]
    frac = (f_n[0] - 0.5) / (f_n[0] - f_n[1]) if f_n[0] != f_n[1] else 0.0
    return Plan(fine, edge, picture, square, axes, (first, last), v_n + frac, float(np.interp(v_n + frac, np.arange(len(dist)), dist)))


# ------------------------------------------------------------------ the samplings
def samplings(fine: np.ndarray, m: int, sigma_px: float) -> dict:
    """The four pictures of :data:`METHODS` from a fine picture ``(m H, m W)`` (one channel)."""
    from scipy.ndimage import gaussian_filter

    Hf, Wf = fine.shape
    H, W = Hf // m, Wf // m

    def blocks(a):
        return a.reshape(H, m, W, m)

    blurred = gaussian_filter(fine, sigma_px * m, mode="nearest", truncate=5.0)
    c = m // 2
    return {"point sampling": blocks(fine)[:, c, :, c], "pixel area": blocks(fine).mean(axis=(1, 3)),
            "optical blur + pixel area": blocks(blurred).mean(axis=(1, 3)), "downsampling after a blur": blocks(blurred)[:, c, :, c]}


def region_energy(a: np.ndarray, b: np.ndarray, rows: tuple, contrast: float) -> float:
    """Covariance of two pictures about their means over ``rows`` (inclusive), over the contrast power."""
    x = a[rows[0]:rows[1] + 1].ravel()
    y = b[rows[0]:rows[1] + 1].ravel()
    return float(np.mean((x - x.mean()) * (y - y.mean())) / contrast)


def run(ctx, plan: Plan, progress=None) -> Outcome:
    cfg = ctx.cfg
    m, sigma = cfg.oversampling, cfg.blur_sigma_px
    cam = ctx.loaded.camera
    total = 3 + (plan.picture is not None)
    fines = render_all([plan.fine, plan.fine], progress, total=total)
    edge_frame = render_all([plan.edge], progress, first_index=2, done_before=2, total=total)[0]
    photo = render_all([plan.picture], progress, first_index=3, done_before=3, total=total)[0] if plan.picture is not None else None
    lum = [np.asarray(fr.radiance, np.float64).mean(axis=2) for fr in fines]
    # the board's two levels: the fine samples of the nearest quarter of the picture (rays at grazing
    # incidence near the horizon may lose their light; the sky is black)
    near = lum[0][3 * lum[0].shape[0] // 4:]
    mid = 0.5 * (near.min() + near.max())
    lo, hi = float(np.median(near[near < mid])), float(np.median(near[near >= mid]))
    contrast = ((hi - lo) / 2.0) ** 2
    pictures = [samplings(x, m, sigma) for x in lum]
    # the prediction, every 4th column of the region's rows
    r0, r1 = plan.region
    vv, uu = np.meshgrid(np.arange(r0, r1 + 1, dtype=np.float64), np.arange(0, cam.width, 4, dtype=np.float64), indexing="ij")
    gx, gz = phase_gradients(cam, uu.ravel(), vv.ravel(), plan.square_m, plan.axes)
    rows, energies = [], {}
    for method in METHODS:
        pred = float(predicted_energy(gx, gz, transfers(method, m, sigma)).mean())
        meas = region_energy(pictures[0][method], pictures[1][method], plan.region, contrast)
        energies[method] = (pred, meas)
        tol = max(TOLERANCE_ENERGY_REL * pred, TOLERANCE_ENERGY_ABS)
        rows.append(Row(f"aliased energy beyond the Nyquist distance, {method} (fraction of the contrast power)", pred, meas, "1", tol))
    profile = energy_profile(cam, plan, pictures, contrast, m, sigma)
    luma = np.asarray(edge_frame.radiance, np.float64).mean(axis=2)
    e = cfg.edge_size
    rows_roi = (e // 2 - 36, e // 2 + 36)  # 72 rows: 6 whole phase cycles of the 1/12 slant
    cols = (e // 2 - 24, e // 2 + 24)
    f, mtf, angle = slanted_edge_mtf(luma[rows_roi[0]:rows_roi[1], cols[0]:cols[1]])
    for q in MTF_FREQUENCIES:
        rows.append(Row(f"slanted-edge MTF of pixel-area sampling at {q:g} cycles/px", float(np.sinc(q)), float(np.interp(q, f, mtf)),
                        "1", TOLERANCE_MTF))
    fig = aliasing_figure(ctx, plan, pictures, photo, profile, energies, (f, mtf, angle, luma), rows)
    pt, ar, bl, ds = (energies[k] for k in METHODS)
    nyq = rows[3 + 1 + MTF_FREQUENCIES.index(0.5)]
    line = (f"beyond the Nyquist distance ({plan.nyquist_distance_m:.1f} m, from the geometry) the aliased energy is, predicted vs measured: "
            f"point sampling {pt[0]:.3f} vs {pt[1]:.3f}, pixel area {ar[0]:.3f} vs {ar[1]:.3f}, optical blur (sigma {sigma:g} px) "
            f"{bl[0]:.4f} vs {bl[1]:.4f}, downsampling after the blur {ds[0]:.4f} vs {ds[1]:.4f}; slanted-edge MTF at Nyquist "
            f"{nyq.measured:.4f} vs sinc(0.5) = {nyq.predicted:.4f} (tolerance {TOLERANCE_MTF:g})")
    return Outcome(rows, fig, line)


def energy_profile(cam, plan, pictures, contrast, m, sigma, band=3):
    """Per band of rows from the region's start down the picture: ground distance, predicted and measured power per method."""
    r0 = plan.region[0]
    stop = min(cam.height, int(plan.nyquist_row) + 12 * band)
    out = []
    for a in range(r0, stop - band + 1, band):
        rows = (a, a + band - 1)
        vv, uu = np.meshgrid(np.arange(a, a + band, dtype=np.float64), np.arange(0, cam.width, 8, dtype=np.float64), indexing="ij")
        gx, gz = phase_gradients(cam, uu.ravel(), vv.ravel(), plan.square_m, plan.axes)
        p = ground_point(cam, np.array([cam.K[0, 2]]), np.array([a + (band - 1) / 2.0]))[0]
        d = float(np.hypot(p[0] - cam.centre[0], p[2] - cam.centre[2]))
        entry = {"distance_m": d}
        for method in METHODS:
            entry[method] = (float(predicted_energy(gx, gz, transfers(method, m, sigma)).mean()),
                             region_energy(pictures[0][method], pictures[1][method], rows, contrast))
        out.append(entry)
    return out


# ------------------------------------------------------------------ the figure
def aliasing_figure(ctx, plan, pictures, photo, profile, energies, edge, rows):
    """The photograph through each sampling; the board's crops; the energy against distance; the slanted-edge MTF."""
    fig = new_figure((13.33, 9.6))
    gs = fig.add_gridspec(3, 1, height_ratios=[1.0, 0.55, 1.05])
    top = gs[0].subgridspec(1, 3)
    m, sigma = ctx.cfg.oversampling, ctx.cfg.blur_sigma_px
    cam = ctx.loaded.camera
    titles = {"point sampling": "point sampling (one sample per pixel)", "pixel area": "pixel-area integration (box filter)",
              "optical blur + pixel area": f"optical blur (Gaussian σ = {sigma:g} px) + pixel area"}
    if photo is not None:
        rad = np.asarray(photo.radiance, np.float64)
        ph = {k: np.stack([samplings(rad[:, :, c], m, sigma)[k] for c in range(3)], axis=2) for k in titles}
        white = float(np.percentile(ph["pixel area"], 99.5))
    for k, method in enumerate(titles):
        ax = fig.add_subplot(top[0, k])
        if photo is not None:
            show_picture(ax, display(ph[method], white), titles[method], fontsize=10)
        else:
            show_picture(ax, display(np.repeat(pictures[0][method][:, :, None], 3, axis=2), 0.8), titles[method], fontsize=10)
    mid = gs[1].subgridspec(1, 4)
    r0 = max(0, plan.region[0] - 4)
    r1 = min(cam.height, int(plan.nyquist_row) + 40)
    c0 = cam.width // 2 - (r1 - r0) * 2
    c1 = cam.width // 2 + (r1 - r0) * 2
    for k, method in enumerate(METHODS):
        ax = fig.add_subplot(mid[0, k])
        crop = pictures[0][method][r0:r1, max(0, c0):c1]
        show_picture(ax, display(np.repeat(crop[:, :, None], 3, axis=2), 0.8), f"the board: {method}", fontsize=9)
        ax.axhline(plan.nyquist_row - r0, color="#ff3d7f", lw=1.0, ls=(0, (4, 2)))
    bottom = gs[2].subgridspec(1, 2, width_ratios=[1.15, 1.0])
    ax = fig.add_subplot(bottom[0, 0])
    d = np.array([p["distance_m"] for p in profile])
    for k, method in enumerate(METHODS):
        c = ACCENT[k % len(ACCENT)]
        ax.plot(d, [p[method][0] for p in profile], color=c, lw=1.6, label=method)
        ax.plot(d, [p[method][1] for p in profile], **{**MEASURED_STYLE, "color": c, "ms": 5})
    ax.axvline(plan.nyquist_distance_m, color="#ff3d7f", lw=1.2, ls=(0, (4, 2)))
    ax.text(plan.nyquist_distance_m, 1.02, " Nyquist distance", color="#ff3d7f", fontsize=8.5, va="bottom", transform=ax.get_xaxis_transform())
    ax.set_xscale("log")
    ax.set_xlabel("distance along the ground (m, log scale; the horizon to the right)")
    ax.set_ylabel("power of the pattern in the picture\n(fraction of the contrast power)")
    ax.set_ylim(-0.02, 1.05)
    ax.grid(True, alpha=0.3, which="both")
    ax.legend(fontsize=7.5, loc="center left", ncol=1, title="lines predicted, circles measured", title_fontsize=7.5)
    formula_box(ax, "beyond z_N every wave is above Nyquist:\nall its power is aliased (≈ √(fy h s))\n"
                    "power = Σ P_nk T²(n∇φ₁ ± k∇φ₂)\nT: sinc(f) pixel, exp(−2π²σ²f²) blur", loc="upper right", fontsize=8)
    ax = fig.add_subplot(bottom[0, 1])
    f, mtf, angle, _ = edge
    keep = f <= 1.2
    ax.plot(f[keep], np.abs(np.sinc(f[keep])), **PREDICTED_STYLE, label="|sinc(f · pitch)|: a pixel's square")
    ax.plot(f[keep], mtf[keep], color=ACCENT[0], lw=1.4, label=f"measured: ISO 12233 slanted edge ({angle:.2f}°)")
    mt = [r for r in rows if r.quantity.startswith("slanted")]
    ax.plot([float(r.quantity.split(" at ")[1].split()[0]) for r in mt], [r.measured for r in mt], **MEASURED_STYLE)
    ax.axvline(0.5, color="0.5", lw=0.9, ls=(0, (3, 2)))
    ax.text(0.5, 0.97, " Nyquist", color="0.35", fontsize=8.5, transform=ax.get_xaxis_transform(), va="top")
    ax.set_xlabel("spatial frequency f (cycles per pixel)")
    ax.set_ylabel("MTF")
    ax.set_ylim(-0.05, 1.05)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="upper right")
    ax.set_title("pixel-area sampling passes what lies beyond Nyquist: sinc(0.5) = 0.64", fontsize=10)
    fig.suptitle("Aliasing: an endless checkerboard sampled at points, over pixel areas, and through a blur", fontsize=14)
    return fig
