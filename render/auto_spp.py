"""``render.spp = "auto"``: as many samples as the Monte Carlo error target needs.

A round renders :data:`PASSES` independent passes of ``n`` spp each (every
pass stratified on its own: passes are few and large), and the engine
estimates each pixel's Monte Carlo standard error from them
(:meth:`render.engine.core.Engine.radiance_and_error`). The target:

* with a ``[sensor]``: the error, in electrons, at most ``render.mc_noise_ratio``
  times the sensor's own temporal noise at that pixel (shot, dark and read
  noise and quantisation predicted from the rendered signal,
  :func:`render.sensor.model.temporal_variance_e`), through the same camera
  equation, CFA and exposure as the sensor stage;
* without one: the error at most ``render.rel_error`` times the radiance.

A pixel's own error estimate has only ``PASSES - 1`` degrees of freedom, so
its upper quantiles over the image are inflated by the estimate's scatter
(for 3 degrees of freedom the 99th percentile of ``s^2 / sigma^2`` is 3.8
even where every pixel has the same error); the variance is therefore
averaged over each pixel's 3 x 3 neighbourhood first (27 degrees of freedom:
1.75 at the 99th percentile), assuming the error varies slowly across the
image.

When fewer than ``render.mc_coverage`` of the pixels meet it, the next round's
pass size is predicted from the error at that coverage, assuming the error
falls as spp^-0.5 (the worst a sampler does; a stratified one falls faster,
so the prediction errs on the side of enough; at most :data:`MAX_GROWTH`
times the last), and the round is rendered
anew with fresh seeds; the frame is the last round, whose error is the one
recorded. ``render.max_spp`` caps the last round's samples per pixel.
Seeds: round ``r`` takes pass seeds ``4r .. 4r + 3`` of the frame's
prefix-stable list, so the same config and seed give the same rounds and
bytes.
"""

from __future__ import annotations

import math
from typing import Any, Callable, Optional

import numpy as np

from .engine.core import Engine
from .seeds import FrameSeeds

#: independent passes per round: the error estimate has PASSES - 1 degrees of freedom
PASSES = 4
#: samples per pixel of each pass of the first round
FIRST_PASS_SPP = 4
#: margin on the predicted pass size (the error estimate itself is noisy)
MARGIN = 1.2
#: largest growth of the pass size from one round to the next: a prediction from a
#: small round (fireflies, few samples) can overshoot; rounds growing 16x cost at
#: most 1/15 more than the last one alone
MAX_GROWTH = 16


def smoothed_error(std_error: np.ndarray) -> np.ndarray:
    """The standard error with its variance averaged over each pixel's 3 x 3 neighbourhood (edges replicated), (H, W, 3)."""
    var = np.pad(np.asarray(std_error, np.float64) ** 2, ((1, 1), (1, 1), (0, 0)), mode="edge")
    H, W = std_error.shape[:2]
    box = sum(var[i:i + H, j:j + W] for i in range(3) for j in range(3)) / 9.0
    return np.sqrt(box)


def error_ratio(loaded: Any, mean: np.ndarray, std_error: np.ndarray) -> tuple[np.ndarray, float]:
    """Per-pixel ratio of the Monte Carlo error to its allowance (<= 1 meets the target), and the target.

    Parameters
    ----------
    loaded : render.config.LoadedConfig
    mean, std_error : ndarray (H, W, 3)
        Radiance and its standard error.

    Returns
    -------
    ratio : ndarray (H, W)
        With a sensor: error / temporal noise, in electrons at each pixel's
        filter; without: the largest error / radiance over the channels.
    target : float
        ``render.mc_noise_ratio`` or ``render.rel_error``: a pixel meets the
        target when its ratio is at most this.
    """
    cfg = loaded.cfg
    with np.errstate(divide="ignore", invalid="ignore"):
        if cfg.sensor is None:
            rel = np.where(std_error > 0, std_error / np.abs(mean), 0.0)
            return np.nan_to_num(rel, nan=np.inf).max(axis=2), cfg.render.rel_error
        from .sensor.channels import channels_for
        from .sensor.exposure import auto_exposure
        from .sensor.model import photon_rates, temporal_variance_e

        s = cfg.sensor
        channels = channels_for(cfg)
        rate = photon_rates(mean, loaded.camera, s, channels)[0].astype(np.float64)
        rate_error = photon_rates(std_error, loaded.camera, s, channels)[0].astype(np.float64)
        t = auto_exposure(rate * s.quantum_efficiency, s)[0] if s.exposure_s == "auto" else float(s.exposure_s)
        signal_e = rate * s.quantum_efficiency * t
        error_e = rate_error * s.quantum_efficiency * t
        ratio = error_e / np.sqrt(temporal_variance_e(signal_e, t, s))
        ratio[signal_e >= s.full_well_e] = 0.0  # a clipped pixel reads full well whatever the noise
        return ratio, cfg.render.mc_noise_ratio


def render_auto(engine: Engine, loaded: Any, seeds: FrameSeeds,
                progress: Optional[Callable[[int, int], None]] = None) -> tuple[np.ndarray, np.ndarray, dict]:
    """Render rounds until the error target is met (or ``max_spp``); see the module docs.

    Returns
    -------
    radiance, std_error : ndarray (H, W, 3) float32
        The last round's mean and its per-pixel Monte Carlo standard error.
    record : dict
        For the frame's JSON ``render`` block: ``spp_used`` (the image's
        samples per pixel), ``spp_rendered`` (all rounds), ``passes``,
        ``pass_seeds``, ``rounds``, ``mc_noise_ratio_achieved`` (with a
        sensor) or ``rel_error_achieved`` (without): the ratio at the
        coverage quantile, and ``mc_coverage_achieved``.
    """
    r = loaded.cfg.render
    n = engine.pass_counts(FIRST_PASS_SPP)[0]
    most = max(1, r.max_spp // PASSES)
    rounds, rendered = [], 0
    while True:
        pass_seeds = seeds.mitsuba(PASSES * (len(rounds) + 1))[-PASSES:]
        mean, error = engine.radiance_and_error(n, PASSES, pass_seeds, progress)
        rendered += PASSES * n
        ratio, target = error_ratio(loaded, mean, smoothed_error(error))
        ratio[np.all(error == 0, axis=2)] = 0.0  # every pass agrees: exact (a black background, a flat field)
        coverage = float(np.mean(ratio <= target))
        achieved = float(np.quantile(ratio, r.mc_coverage))
        rounds.append({"pass_spp": n, "coverage": coverage, "ratio": achieved if math.isfinite(achieved) else None})
        if coverage >= r.mc_coverage or n >= most:
            break
        factor = (achieved / target) ** 2 * MARGIN if math.isfinite(achieved) else 4.0
        n = engine.pass_counts(min(most, MAX_GROWTH * n, max(2 * n, math.ceil(n * factor))))[0]
    key = "mc_noise_ratio_achieved" if loaded.cfg.sensor is not None else "rel_error_achieved"
    record = {"spp_used": PASSES * n, "spp_rendered": rendered, "passes": [n] * PASSES, "pass_seeds": pass_seeds,
              "rounds": rounds, key: rounds[-1]["ratio"], "mc_coverage_achieved": coverage}
    return mean, error, record
