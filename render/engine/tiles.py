"""Tiles: every pixel gets its whole sample count in one stratified pass.

A stratified sampler (multijitter, DESIGN.md) spreads a pixel's ``n`` samples
over an ``n``-cell grid; splitting the samples into passes restarts that grid
each pass and the noise falls as spp^-0.5 instead of spp^-0.7. So a frame is
never split in samples, only in space: the film is one tile of a fixed size,
the camera plugin's tile origin is an opaque value (one kernel serves every
tile), and tiles at the right and bottom edges are padded and cropped.

The tile size depends on the image size, the sample count and
``render.memory_gb`` only, never on the machine, so one config gives the
same tiles, seeds and bytes everywhere. The memory model is measured
(``bench/memory.py``): Mitsuba's LLVM wavefront does not store per-sample
state, so a render's memory grows with the film's pixels, not its samples.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import KeyedError

#: Dr.Jit indexes a wavefront with 32-bit integers: one launch stays below this many samples
MAX_SAMPLES_PER_LAUNCH = 1 << 31
#: resident memory of the process before any image array (Python, Mitsuba, Dr.Jit, a scene), bytes
BASE_BYTES = 0.6e9
#: bytes per pixel of the film while a tile renders (Mitsuba's image block, the wavefront's per-pixel state)
TILE_PIXEL_BYTES = 150
#: bytes per pixel of the whole image held at once (accumulated radiance, ground truth,
#: the sensor stage and the ISP's intermediate arrays, the EXR being written)
IMAGE_PIXEL_BYTES = 150


@dataclass(frozen=True)
class TilePlan:
    """How an image is cut into tiles of one size.

    Attributes
    ----------
    width, height : int
        Tile size (pixels): the film the kernel is compiled for.
    image_width, image_height : int
        The image (pixels).
    """

    width: int
    height: int
    image_width: int
    image_height: int

    @property
    def columns(self) -> int:
        return math.ceil(self.image_width / self.width)

    @property
    def rows(self) -> int:
        return math.ceil(self.image_height / self.height)

    @property
    def count(self) -> int:
        return self.columns * self.rows

    def origins(self) -> list[tuple[int, int]]:
        """Top-left pixel ``(x0, y0)`` of every tile, row by row."""
        return [(c * self.width, r * self.height) for r in range(self.rows) for c in range(self.columns)]

    def crop(self, x0: int, y0: int) -> tuple[slice, slice, slice, slice]:
        """``(image rows, image cols, tile rows, tile cols)`` of the part of tile ``(x0, y0)`` inside the image."""
        h = min(self.height, self.image_height - y0)
        w = min(self.width, self.image_width - x0)
        return slice(y0, y0 + h), slice(x0, x0 + w), slice(0, h), slice(0, w)


def peak_bytes(width: int, height: int, tile_pixels: int) -> float:
    """Modelled peak resident memory (bytes) of a frame rendered in tiles of ``tile_pixels``."""
    return BASE_BYTES + IMAGE_PIXEL_BYTES * width * height + TILE_PIXEL_BYTES * tile_pixels


def plan_tiles(width: int, height: int, spp: int, memory_gb: float) -> TilePlan:
    """The largest tiles that keep the frame within ``memory_gb`` (GB = 1e9 bytes).

    One tile when the whole image fits; else full-width bands of equal height
    (as few as fit, then balanced so that the last one is padded least); else,
    for an image whose single row does not fit, runs of one row.

    Raises
    ------
    KeyedError
        ``render.memory_gb`` when not even one pixel's tile fits.
    """
    budget = memory_gb * 1e9
    room = budget - peak_bytes(width, height, 0)
    max_pixels = min(int(room // TILE_PIXEL_BYTES) if room > 0 else 0, MAX_SAMPLES_PER_LAUNCH // spp)
    if max_pixels < 1:
        need = peak_bytes(width, height, 1) / 1e9
        raise KeyedError("render.memory_gb", f"{memory_gb:g} GB cannot hold a {width} x {height} frame and one tile of it (at least {need:.3g} GB)")
    if max_pixels >= width * height:
        return TilePlan(width, height, width, height)
    if max_pixels >= width:
        n = math.ceil(height / (max_pixels // width))
        return TilePlan(width, math.ceil(height / n), width, height)
    n = math.ceil(width / max_pixels)
    return TilePlan(math.ceil(width / n), 1, width, height)


def tile_seed(pass_seed: int, slice_index: int, tile_index: int) -> int:
    """Sampler seed of one tile of one time slice: slice 0, tile 0 keeps the frame's own seed.

    Mitsuba seeds a pixel's samples from the seed and the pixel's index in the
    film, so tiles sharing a seed would repeat one noise pattern.
    """
    if slice_index == 0 and tile_index == 0:
        return int(pass_seed)
    return int(np.random.SeedSequence([int(pass_seed), int(slice_index), int(tile_index)]).generate_state(1, np.uint32)[0])
