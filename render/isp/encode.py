"""Display encoding: linear sRGB to 8-bit sRGB with colour-science's transfer function.

The 8-bit code of a linear value ``x`` is ``round(255 * oetf(x))``, which
steps from ``k - 1`` to ``k`` where ``oetf(x) = (k - 1/2) / 255``. So the
whole encoding is 255 thresholds ``t_k = eotf((k - 1/2) / 255)``: computed
once with colour-science's sRGB decoding and cached on disk, because
``import colour`` alone costs 1.5 s of CPU (matplotlib, SciPy) in every
``render image`` process, more than the rest of our overhead together.
"""

from __future__ import annotations

import functools
import importlib
import os
import threading
from importlib.metadata import version
from pathlib import Path

import numpy as np

_prefetch = None


def prefetch_colour() -> None:
    """Start importing colour-science in a background thread (idempotent).

    Mitsuba releases the GIL while its kernels run, so a frame that will need
    colour-science (demosaicing imports it) starts the import before
    rendering and finds it done afterwards; Python's import lock makes the
    later ``import colour`` wait if it is not.
    """
    global _prefetch
    if _prefetch is None:
        _prefetch = threading.Thread(target=importlib.import_module, args=("colour",), daemon=True)
        _prefetch.start()


@functools.cache
def _colour_science_version() -> str:
    return version("colour-science")  # a scan of the installed packages' metadata: a few ms, so once


def thresholds_path() -> Path:
    """Where the thresholds are cached: per colour-science version, under ``$XDG_CACHE_HOME/render``."""
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "render"
    return base / f"srgb8-thresholds-colour-science-{_colour_science_version()}.npy"


def thresholds_cached() -> bool:
    return thresholds_path().is_file()


@functools.cache
def srgb8_thresholds() -> np.ndarray:
    """The 255 linear values ``t_k = eotf((k - 1/2) / 255)``, k = 1..255, float64.

    ``eotf`` is ``colour.cctf_decoding(..., function="sRGB")``. Read from the
    cache when it holds exactly that; otherwise computed and cached (a
    read-only home only costs the import again next time).
    """
    path = thresholds_path()
    try:
        t = np.load(path)
        if t.shape == (255,) and t.dtype == np.float64 and np.all(np.diff(t) > 0):
            return t
    except (OSError, ValueError):
        pass
    import colour

    t = np.asarray(colour.cctf_decoding((np.arange(1, 256) - 0.5) / 255.0, function="sRGB"), np.float64)
    try:
        from ..io.atomic import atomic_path

        with atomic_path(path) as tmp:
            with open(tmp, "wb") as f:
                np.save(f, t)
    except OSError:
        pass
    return t


def srgb_8bit(linear: np.ndarray) -> np.ndarray:
    """Encode linear sRGB values (1.0 = white) to uint8 with the sRGB OETF.

    Equal to ``round(255 * colour.cctf_encoding(clip(x, 0, 1), "sRGB"))``
    (see the module docstring; NaN encodes as 0).

    Parameters
    ----------
    linear : ndarray (H, W, 3)
        Linear, display-referred values; clipped to [0, 1].

    Returns
    -------
    ndarray (H, W, 3), uint8
    """
    x = np.nan_to_num(np.asarray(linear), nan=0.0)
    return np.searchsorted(srgb8_thresholds(), x, side="right").astype(np.uint8)
