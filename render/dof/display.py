"""Display encoding of the sweep's renders: one fixed exposure for every panel and frame."""

from __future__ import annotations

import numpy as np

#: ``1 - exp(-EXPOSURE L / L_peak)`` per channel: a target in focus saturates
#: (to white where it is bright), and one spread over 8 times its own
#: diameter (1/64 of the radiance) still shows at about 45 % in sRGB
EXPOSURE = 12.0


def display_rgb8(radiance: np.ndarray, peak_radiance: float) -> np.ndarray:
    """8-bit sRGB picture of a linear render (H, W, 3), the same exposure for all.

    Parameters
    ----------
    radiance : ndarray (H, W, 3)
        Linear radiance (W m^-2 sr^-1).
    peak_radiance : float
        The brightest target's largest channel: the exposure is relative to it,
        so that panels compare (a wider blur is dimmer, as in a camera).
    """
    from ..isp.encode import srgb_8bit

    return srgb_8bit(1.0 - np.exp(-EXPOSURE * np.asarray(radiance, np.float64) / peak_radiance))
