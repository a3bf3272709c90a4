"""Colour filter arrays: the 2x2 Bayer layouts of ``colour_demosaicing``.

A pattern such as ``"RGGB"`` lists the colours of the top-left 2x2 block row
by row: pixel ``(row, col)`` has colour ``pattern[2 * (row % 2) + col % 2]``,
exactly as :func:`colour_demosaicing.masks_CFA_Bayer` lays it out.
``"none"`` is a monochrome sensor (no filters): a pixel sums all channels.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

PATTERNS = ("RGGB", "BGGR", "GRBG", "GBRG")
_INDEX = {"R": 0, "G": 1, "B": 2}


def offsets(pattern: str) -> list[tuple[int, int, int]]:
    """``(row offset, column offset, channel index)`` of the four sites of a Bayer block."""
    if pattern not in PATTERNS:
        raise ValueError(f"unknown CFA pattern {pattern!r}")
    return [(i // 2, i % 2, _INDEX[c]) for i, c in enumerate(pattern)]


def mosaic(image: np.ndarray, pattern: str, mono_scale: float = 1.0) -> np.ndarray:
    """Sample an (H, W, 3) image through the filter array, (H, W).

    Each pixel keeps the channel of its filter; for ``"none"`` it takes the
    sum of the channels times ``mono_scale``. The dtype is kept.
    """
    if pattern == "none":
        out = image.sum(axis=2, dtype=image.dtype)
        return out * image.dtype.type(mono_scale) if mono_scale != 1.0 else out
    out = np.empty(image.shape[:2], image.dtype)
    for dy, dx, ch in offsets(pattern):
        out[dy::2, dx::2] = image[dy::2, dx::2, ch]
    return out


def channel_means(mosaic_image: np.ndarray, pattern: str) -> np.ndarray:
    """Mean of the pixels of each colour, (3,) float64 (all three the same for ``"none"``)."""
    if pattern == "none":
        return np.full(3, float(mosaic_image.mean(dtype=np.float64)))
    sums, counts = np.zeros(3), np.zeros(3)
    for dy, dx, ch in offsets(pattern):
        block = mosaic_image[dy::2, dx::2]
        sums[ch] += block.sum(dtype=np.float64)
        counts[ch] += block.size
    return np.divide(sums, counts, out=np.zeros(3), where=counts > 0)


def scale_channels(mosaic_image: np.ndarray, pattern: str, gains: Sequence[float] | np.ndarray) -> np.ndarray:
    """Multiply each colour's pixels by its gain (in place for float arrays), returned."""
    if pattern == "none":
        return mosaic_image
    for dy, dx, ch in offsets(pattern):
        mosaic_image[dy::2, dx::2] *= gains[ch]
    return mosaic_image
