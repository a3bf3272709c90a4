"""Automatic exposure: a stated percentile of the electrons at a stated fraction of full well."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .config import SensorCfg

#: the longest exposure "auto" chooses (seconds), for scenes that are (nearly) black
AUTO_EXPOSURE_MAX_S = 30.0


def auto_exposure(electron_rate: np.ndarray, sensor: SensorCfg) -> tuple[float, dict]:
    """Exposure that puts the ``auto_exposure_percentile`` of the electrons at ``auto_exposure_fraction`` of full well.

    The electrons are the noise-free signal: photoelectrons without the PRNU
    pattern, plus dark current; ``t = fraction * full_well / percentile(rate)``,
    at most :data:`AUTO_EXPOSURE_MAX_S`.

    Parameters
    ----------
    electron_rate : ndarray (H, W)
        Mean photoelectrons per second of every pixel (after the CFA).
    sensor : render.config.SensorCfg

    Returns
    -------
    exposure_s : float
    info : dict
        What the metadata records: the percentile's rate and whether the cap applied.
    """
    rate = float(np.percentile(electron_rate, sensor.auto_exposure_percentile)) + sensor.dark_current_e_per_s
    target = sensor.auto_exposure_fraction * sensor.full_well_e
    t = target / rate if rate > 0 else AUTO_EXPOSURE_MAX_S
    limited = t > AUTO_EXPOSURE_MAX_S
    t = min(t, AUTO_EXPOSURE_MAX_S)
    return t, {"percentile": sensor.auto_exposure_percentile, "fraction_of_full_well": sensor.auto_exposure_fraction,
               "percentile_rate_e_per_s": rate, "limited_to_max_s": limited}
