"""Display encoding: linear sRGB to 8-bit sRGB with colour-science's transfer function.

The 8-bit code of a linear value ``x`` is ``round(255 * oetf(x))``, which
steps from ``k - 1`` to ``k`` where ``oetf(x) = (k - 1/2) / 255``. So the
whole encoding is 255 thresholds ``t_k = eotf((k - 1/2) / 255)``: computed
once with colour-science's sRGB decoding and cached on disk, because
``import colour`` alone costs 1.5 s of CPU (matplotlib, SciPy) in every
``render image`` process, more than the rest of our overhead together.

A value's code is the count of thresholds at or below it. Rather than a
binary search per value, the value's bits say where it is: sign, exponent and the top 7 mantissa bits name a bucket of
relative width at most 2^-7 = 0.78 %, whose code at its bottom is
tabulated. Neighbouring thresholds are at least 0.89 % apart (the OETF's
slope; the closest pair is at the top), so at most one lies inside a bucket
and a single comparison finishes the code: 1.2 ms instead of 10 for a
256 x 256 frame, the same codes.
"""

from __future__ import annotations

import functools
import os
from importlib.metadata import version
from pathlib import Path

import numpy as np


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


#: the bits of a float that name its bucket (sign, exponent, top 7 mantissa bits): unsigned view and shift
_BUCKET_BITS = {np.dtype(np.float32): (np.uint32, 16), np.dtype(np.float64): (np.uint64, 45)}


@functools.cache
def _bucket_table(dtype: np.dtype) -> tuple[np.ndarray, np.ndarray]:
    """``(code at each bucket's bottom, threshold above each code)`` for floats of ``dtype`` in [0, 1].

    The thresholds are rounded up to ``dtype`` (the least value >= t): for a
    value ``x`` of that type, ``x >= t`` exactly when ``x >= rounded t``.
    """
    uint, shift = _BUCKET_BITS[dtype]
    t64 = srgb8_thresholds()
    t = t64.astype(dtype)
    t = np.where(t.astype(np.float64) < t64, np.nextafter(t, dtype.type(np.inf)), t)
    buckets = np.arange((int(np.array(1.0, dtype).view(uint)) >> shift) + 1, dtype=uint)
    bottom = (buckets << uint(shift)).view(dtype)
    top = ((buckets << uint(shift)) | uint((1 << shift) - 1)).view(dtype)
    base = np.searchsorted(t, bottom, side="right")
    if np.any(np.searchsorted(t, top, side="right") - base > 1):  # the one-comparison premise (module docstring)
        raise AssertionError("two sRGB thresholds in one bucket")
    return base.astype(np.uint8), np.append(t, dtype.type(np.inf))


def srgb_8bit(linear: np.ndarray) -> np.ndarray:
    """Encode linear sRGB values (1.0 = white) to uint8 with the sRGB OETF.

    Equal to ``round(255 * colour.cctf_encoding(clip(x, 0, 1), "sRGB"))``
    (see the module docstring; NaN encodes as 0): the count of thresholds
    ``t_k <= x``, compared in the input's precision (float32 or float64;
    other types as float64).

    Parameters
    ----------
    linear : ndarray (H, W, 3)
        Linear, display-referred values; clipped to [0, 1].

    Returns
    -------
    ndarray (H, W, 3), uint8
    """
    x = np.asarray(linear)
    if x.dtype not in _BUCKET_BITS:
        x = x.astype(np.float64)
    x = np.minimum(np.fmax(x, 0.0), 1.0)  # fmax takes NaN to 0
    uint, shift = _BUCKET_BITS[x.dtype]
    base, above = _bucket_table(x.dtype)
    code = base[(x.view(uint) << uint(1)) >> uint(shift + 1)]  # the sign bit shifted out: -0.0 is 0.0's bucket
    return code + (x >= above[code])
