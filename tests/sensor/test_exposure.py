"""Automatic exposure (render.sensor.exposure): the chosen percentile of the signal lands at the chosen fraction of full well.

Reference: numpy's percentile of the electron rates the function is given
(plus the dark current every pixel collects), and the definition: after an
exposure ``t`` a pixel holds ``rate t`` electrons, so the percentile pixel
must hold ``fraction * full_well``.
"""

from __future__ import annotations

import numpy as np
import pytest

from render.sensor.config import SensorCfg
from render.sensor.exposure import AUTO_EXPOSURE_MAX_S, auto_exposure


def rates(seed=1, shape=(48, 64)):
    """Photoelectrons per second of a scene with a long tail of bright pixels (log-normal)."""
    return np.random.default_rng(seed).lognormal(8.0, 1.5, shape)


@pytest.mark.parametrize("percentile, fraction", [(99.0, 0.8), (50.0, 0.5), (100.0, 1.0), (5.0, 0.1)])
def test_percentile_pixel_reaches_the_fraction_of_full_well(percentile, fraction):
    s = SensorCfg(exposure_s="auto", auto_exposure_percentile=percentile, auto_exposure_fraction=fraction,
                  full_well_e=25000.0, dark_current_e_per_s=40.0)
    rate = rates()
    t, info = auto_exposure(rate, s)
    electrons = (rate + s.dark_current_e_per_s) * t
    reached = np.percentile(electrons, percentile) / s.full_well_e
    print(f"percentile {percentile}: t = {t:.4e} s puts it at {reached:.6f} of full well (target {fraction})")
    # the percentile is linear in a common scale factor: exact up to rounding
    assert reached == pytest.approx(fraction, rel=1e-12)
    assert info["percentile_rate_e_per_s"] == pytest.approx(np.percentile(rate, percentile) + 40.0, rel=1e-12)
    assert info["limited_to_max_s"] is False
    # the share of pixels above the target is what the percentile says (clipped highlights)
    assert np.mean(electrons > fraction * s.full_well_e) == pytest.approx(1 - percentile / 100, abs=1 / rate.size)


def test_dark_current_counts_as_signal():
    """A black scene is exposed until the dark current alone fills the fraction of full well (if that fits in the cap)."""
    s = SensorCfg(exposure_s="auto", full_well_e=10000.0, dark_current_e_per_s=1000.0)
    t, info = auto_exposure(np.zeros((8, 8)), s)
    assert t == pytest.approx(0.8 * 10000.0 / 1000.0, rel=1e-15) and not info["limited_to_max_s"]


@pytest.mark.parametrize("dark", [0.0, 1.0])
def test_a_nearly_black_scene_is_capped(dark):
    s = SensorCfg(exposure_s="auto", full_well_e=10000.0, dark_current_e_per_s=dark)
    t, info = auto_exposure(np.full((8, 8), 1e-3), s)
    uncapped = 0.8 * 10000.0 / (1e-3 + dark)
    assert uncapped > AUTO_EXPOSURE_MAX_S
    assert t == AUTO_EXPOSURE_MAX_S and info["limited_to_max_s"] is True
    t0, info0 = auto_exposure(np.zeros((8, 8)), s.model_copy(update={"dark_current_e_per_s": 0.0}))
    assert t0 == AUTO_EXPOSURE_MAX_S  # nothing at all: no division by zero, the cap
    assert info0["percentile_rate_e_per_s"] == 0.0


def test_exposure_scales_inversely_with_the_light():
    s = SensorCfg(exposure_s="auto", dark_current_e_per_s=0.0)
    rate = rates(seed=3)
    t1, _ = auto_exposure(rate, s)
    t2, _ = auto_exposure(4.0 * rate, s)
    assert t1 / t2 == pytest.approx(4.0, rel=1e-12)
