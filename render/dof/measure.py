"""Measure a blur-circle diameter from a rendered image: second moments of a blur disk.

A thin lens images a point at depth ``z`` to a uniform disk of diameter
``c``, whose per-axis variance is ``c^2 / 16``. A target disk facing the
camera has a sharp image that is itself a uniform disk of diameter ``d``
(variance ``d^2 / 16``), and its defocused image is the convolution of the
two; the film's box filter convolves once more with a 1-pixel square
(variance ``1/12`` per axis). Variances add under convolution, so with
``var`` the measured per-axis variance (mean of x and y)::

    c = sqrt(16 (var - 1/12) - d^2)

Only the pixels of the image enter; the thin-lens formula does not.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

#: variance of the film's 1-pixel box filter, per axis (px^2)
BOX_VARIANCE_PX2 = 1.0 / 12.0
#: a window whose outermost ring of pixels holds more than this fraction of
#: its light is too small for the blur disk (the moment would come out low)
MAX_RING_FRACTION = 1e-3


def blur_diameter_px(luma: np.ndarray, centre_uv: ArrayLike, half_px: int, source_px: float) -> float:
    """Blur-circle diameter (pixels) of the disk near ``centre_uv``, or NaN.

    Parameters
    ----------
    luma : ndarray (H, W)
        Linear image (any positive combination of the channels), black
        everywhere but the targets.
    centre_uv : (2,) array_like
        Where to centre the square window (pixels, OpenCV: pixel centres are
        integers); the moments are taken about the light's own centroid.
    half_px : int
        The window spans ``centre +- half_px`` pixels (clipped to the image).
    source_px : float
        Diameter of the target's sharp image (pixels), taken out in quadrature.

    Returns
    -------
    float
        ``sqrt(max(16 (var - 1/12) - source_px^2, 0))``; NaN when the window
        holds no light or its border ring more than :data:`MAX_RING_FRACTION`
        of it (the disk spills out of its window).
    """
    H, W = luma.shape
    u0, v0 = (int(round(float(c))) for c in centre_uv)
    u1, u2 = max(u0 - half_px, 0), min(u0 + half_px + 1, W)
    v1, v2 = max(v0 - half_px, 0), min(v0 + half_px + 1, H)
    win = np.asarray(luma[v1:v2, u1:u2], np.float64)
    total = win.sum()
    if not total > 0:
        return float("nan")
    if total - win[1:-1, 1:-1].sum() > MAX_RING_FRACTION * total:
        return float("nan")
    vv, uu = np.mgrid[v1:v2, u1:u2]
    mu, mv = (win * uu).sum() / total, (win * vv).sum() / total
    var = 0.5 * ((win * (uu - mu) ** 2).sum() + (win * (vv - mv) ** 2).sum()) / total
    return math.sqrt(max(16.0 * (var - BOX_VARIANCE_PX2) - source_px ** 2, 0.0))
