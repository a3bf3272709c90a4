"""Display encoding: linear sRGB to 8-bit sRGB with colour-science's transfer function."""

from __future__ import annotations

import numpy as np


def srgb_8bit(linear: np.ndarray) -> np.ndarray:
    """Encode linear sRGB values (1.0 = white) to uint8 with the sRGB OETF.

    Parameters
    ----------
    linear : ndarray (H, W, 3)
        Linear, display-referred values; clipped to [0, 1] before encoding.

    Returns
    -------
    ndarray (H, W, 3), uint8
    """
    import colour  # slow to import (matplotlib, scipy): only when an image is encoded

    v = colour.cctf_encoding(np.clip(np.nan_to_num(linear, nan=0.0), 0.0, 1.0), function="sRGB")
    return np.round(v * 255.0).astype(np.uint8)
