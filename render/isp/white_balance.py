"""White balance: per-channel gains applied to the mosaic before demosaicing."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..sensor import cfa


def gains(mosaic: np.ndarray, pattern: str, mode: str | Sequence[float]) -> np.ndarray:
    """The (3,) gains of ``[isp] white_balance``.

    Parameters
    ----------
    mosaic : ndarray (H, W)
        Linear mosaic, black level removed.
    pattern : str
        CFA pattern; ``"none"`` (monochrome) always gives ones.
    mode : "gray_world", "none" or sequence of 3 floats
        Gray world: each channel's mean is brought to the green mean, then
        the gains are scaled so that the smallest is 1 (no channel is dimmed,
        so saturated pixels stay white). ``"none"``: ones. Three numbers:
        those gains as given.
    """
    if pattern == "none" or mode == "none":
        return np.ones(3)
    if not isinstance(mode, str):
        return np.asarray(mode, float)
    means = cfa.channel_means(mosaic, pattern)
    if not np.all(means > 0):  # a black channel has no colour to balance
        return np.ones(3)
    g = means[1] / means
    return g / g.min()
