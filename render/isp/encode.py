"""Display encoding: linear sRGB to 8-bit sRGB with colour-science's transfer function."""

from __future__ import annotations

import importlib
import threading

import numpy as np

_prefetch = None


def prefetch_colour() -> None:
    """Start importing colour-science in a background thread (idempotent).

    ``import colour`` takes 1.5 s (it pulls in matplotlib and scipy). Mitsuba
    releases the GIL while its kernels run, so a frame starts the import
    before rendering and finds it done when it encodes the image; Python's
    import lock makes the later ``import colour`` wait if it is not.
    """
    global _prefetch
    if _prefetch is None:
        _prefetch = threading.Thread(target=importlib.import_module, args=("colour",), daemon=True)
        _prefetch.start()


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
