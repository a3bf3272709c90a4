"""Diffraction across the field of a real lens: each pixel's PSF from the pupil it sees, as a spatially varying convolution.

``camera.lens.diffraction_psf = "field"`` (a real lens, ``model = "lens"``)
replaces the single Airy kernel of :mod:`render.sensor.diffraction` by
kernels computed at a grid of sensor points from the lens itself
(:func:`render.camera.lens.wavefront.wavefront_psf` with ``aberrations =
False``): the Fraunhofer pattern of the exit pupil as that point sees it,
vignetted by every clear aperture (off axis a "cat's eye", so the pattern
widens across the field's direction and turns with it).

**Why the pupil's diffraction only.** The render traces real rays through
the lens, so defocus (at every depth) and the geometric aberrations are
already in the image; what the rays miss is diffraction. Convolving with
the wave-optics PSF including the wavefront error would count the
aberrations twice. The pupil's own pattern is what a ray-traced image needs:
on axis, with an unvignetted circular pupil, it is the Airy pattern of the
working f-number, the :mod:`~render.sensor.diffraction` case. (The full
wave-optics PSF of the plane in focus, aberrations included, is
:func:`~render.camera.lens.wavefront.wavefront_psf` and ``render lens``'s
report; convolving geometric blur with the pupil's pattern overstates the
blur of a nearly diffraction-limited point by up to the Airy core's width.)

**Colour.** Without the wavefront error the pattern at wavelength
``lambda`` is the one at :data:`REFERENCE_NM` scaled by ``lambda /
REFERENCE_NM`` (the pupil's shape in direction cosines is taken at the
reference wavelength: dispersion moves its edges by far less than a pupil
sample). Each channel's kernel is the photon-weighted sum over the
channel's wavelengths (:func:`render.sensor.diffraction.channel_spectra`),
each pattern integrated exactly over the pixels (an integral image of the
FFT samples, bilinear in between), truncated where at most
:data:`~render.sensor.diffraction.ENERGY_TOLERANCE` of the energy lies
outside, and renormalised to 1.

**Cost.** One pattern per node (an FFT of :data:`PUPIL_SAMPLES` pupil
samples padded to at least :data:`FFT_SAMPLES`, longer when the pixels are
small against ``2 lambda N``, so that each pixel holds
:data:`SAMPLES_PER_PIXEL` samples across); with the optical axis at the
image centre only one quadrant's nodes are computed and the others
mirrored (the lens is symmetric about every meridional plane). The kernels
are kept per lens setting (:func:`cached_field_psfs`).

**Spatially varying convolution** (:func:`apply`): kernels at the corners
of ``psf_tiles = [across, down]`` tiles (nodes on pixel centres, the image's
corners included). A source pixel's light spreads by the bilinear blend of
its four surrounding nodes' kernels: the image is split into one weighted
copy per node (bilinear weights, summing to 1 at every pixel), each
convolved by FFT with its node's kernel over the region its weights cover,
and the results summed. So every source's energy is kept, a source on a
node spreads by exactly that node's kernel, and the cost is about four
whole-image convolutions per channel. Edges are mirrored, as in
:mod:`render.sensor.diffraction`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
import scipy.fft
from scipy.signal import fftconvolve

from ..camera.lens.wavefront import wavefront_psf
from .diffraction import ENERGY_TOLERANCE, MAX_HALF_WIDTH_PX, ChannelSpectrum, channel_spectra

#: the wavelength whose pupil pattern is computed; the others are scaled from it
REFERENCE_NM = 550.0
#: pupil samples across the pupil: the pattern's window is this many times 2 lambda N (+-64 lambda N: beyond the
#: Airy pattern's 99.5 % radius, 40.5 lambda N)
PUPIL_SAMPLES = 64
#: shortest FFT of the pattern (samples 0.25 lambda N apart)
FFT_SAMPLES = 512
#: pattern samples per pixel at least (the FFT is lengthened for pixels smaller than 2 lambda N)
SAMPLES_PER_PIXEL = 8
#: default tiles across and down
DEFAULT_TILES = (6, 4)


@dataclass(frozen=True)
class FieldPSFs:
    """Kernels at a grid of nodes, per channel.

    Attributes
    ----------
    nodes_u, nodes_v : ndarray
        Pixel columns (gx,) and rows (gy,) of the nodes.
    kernels : ndarray, shape (3, gy, gx, 2h + 1, 2h + 1)
        Per channel and node, summing to 1; entry ``[c, j, i, a, b]`` is the
        share of a source's light at node ``(i, j)`` landing ``a - h`` rows
        and ``b - h`` columns away.
    energy_outside : ndarray, shape (3, gy, gx)
        Share of each pattern's energy beyond its truncation, moved into the kernel.
    spectra : tuple of ChannelSpectrum
    tiles : tuple of int
    """

    nodes_u: np.ndarray
    nodes_v: np.ndarray
    kernels: np.ndarray
    energy_outside: np.ndarray
    spectra: tuple
    tiles: tuple

    @property
    def half_width(self) -> int:
        return self.kernels.shape[-1] // 2

    def apply(self, irradiance: np.ndarray) -> np.ndarray:
        """:func:`apply` with these kernels."""
        return apply(irradiance, self)

    def describe(self) -> dict:
        """:func:`describe` of these kernels."""
        return describe(self)


def _integral_image(psf: np.ndarray) -> np.ndarray:
    """``S[i, j]``: the PSF's sum over samples ``[:i, :j]``, shape (N + 1, N + 1)."""
    s = np.zeros((psf.shape[0] + 1, psf.shape[1] + 1))
    s[1:, 1:] = psf.cumsum(axis=0).cumsum(axis=1)
    return s


def _bilinear(table: np.ndarray, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """``table`` at fractional indices (clamped to its edges)."""
    n0, n1 = table.shape
    i = np.clip(i, 0.0, n0 - 1.0)
    j = np.clip(j, 0.0, n1 - 1.0)
    i0 = np.minimum(np.floor(i).astype(int), n0 - 2)
    j0 = np.minimum(np.floor(j).astype(int), n1 - 2)
    fi, fj = i - i0, j - j0
    return ((1 - fi) * (1 - fj) * table[i0, j0] + (1 - fi) * fj * table[i0, j0 + 1]
            + fi * (1 - fj) * table[i0 + 1, j0] + fi * fj * table[i0 + 1, j0 + 1])


def pixel_kernel(table: np.ndarray, dx_mm: float, spectrum: ChannelSpectrum, pitch_mm: float, half_width: int) -> tuple[np.ndarray, float]:
    """One channel's pixel-integrated kernel from a pattern sampled at :data:`REFERENCE_NM`.

    Parameters
    ----------
    table : ndarray (N + 1, N + 1)
        The integral image (:func:`_integral_image`) of the pattern (which
        sums to 1; sample ``[i, j]`` at lens-coordinate offset
        ``x = (j - N // 2) dx``, ``y = (i - N // 2) dx``).
    dx_mm : float
    spectrum : ChannelSpectrum
    pitch_mm : float
    half_width : int

    Returns
    -------
    kernel : ndarray (2h + 1, 2h + 1)
        Rows along the sensor's ``v`` (lens ``+y``), columns along ``u``
        (lens ``-x``: :meth:`LensSystem.sensor_points`), summing to 1.
    energy_outside : float
        What the truncation left out (before the renormalisation).
    """
    n = table.shape[0] - 1
    h = half_width
    edges = (np.arange(2 * h + 2) - h - 0.5) * pitch_mm  # pixel edges, offsets from the source's centre
    w = spectrum.weights / spectrum.weights.sum()
    kernel = np.zeros((2 * h + 1, 2 * h + 1))
    for lam, weight in zip(spectrum.wavelengths_nm, w):
        scale = REFERENCE_NM / lam  # the pattern at lam is the reference one stretched by lam / REFERENCE_NM
        # sample k covers offsets [(k - n//2 - 0.5) dx, (k - n//2 + 0.5) dx): S index k at the offset's lower edge
        rows = edges * scale / dx_mm + n // 2 + 0.5
        cols = -edges[::-1] * scale / dx_mm + n // 2 + 0.5  # u grows towards lens -x
        s = _bilinear(table, rows[:, None], cols[None, :])
        cells = s[1:, 1:] - s[:-1, 1:] - s[1:, :-1] + s[:-1, :-1]
        kernel += weight * cells[:, ::-1]
    total = float(kernel.sum())
    return kernel / total, 1.0 - total


def _half_width(psf: np.ndarray, dx_mm: float, spectra: Sequence[ChannelSpectrum], pitch_mm: float) -> int:
    """Pixels the kernel needs so that at most ENERGY_TOLERANCE of the reddest light lies beyond it."""
    n = psf.shape[0]
    c = np.arange(n) - n // 2
    ring = np.hypot(c[:, None], c[None, :]).astype(int).ravel()  # rings one sample wide
    energy = np.cumsum(np.bincount(ring, weights=psf.ravel()))
    radius = (int(np.searchsorted(energy, 1.0 - ENERGY_TOLERANCE)) + 1) * dx_mm
    longest = max(float(sp.wavelengths_nm[-1]) for sp in spectra)
    return int(np.ceil(radius * longest / REFERENCE_NM / pitch_mm + 0.5))


def field_psfs(system, sensitivities, tiles: tuple[int, int] = DEFAULT_TILES) -> FieldPSFs:
    """The kernels of every node of ``tiles`` for a lens system (:class:`~render.camera.lens.system.LensSystem`).

    Parameters
    ----------
    system : LensSystem
        Its pixel grid (``width``, ``height``, ``cx``, ``cy``, ``pixel_pitch_mm``) places the nodes.
    sensitivities : render.sensor.channels.Sensitivities or None
        The channels' spectral curves (None: the RGB boxes).
    tiles : (int, int)
        Tiles across and down.

    Raises
    ------
    ValueError
        A kernel wider than :data:`~render.sensor.diffraction.MAX_HALF_WIDTH_PX`, or a node no ray reaches.
    """
    spectra = channel_spectra(sensitivities)
    nodes_u = np.linspace(0.0, system.width - 1.0, tiles[0] + 1)
    nodes_v = np.linspace(0.0, system.height - 1.0, tiles[1] + 1)
    # the lens is symmetric about the meridional planes through the axis: with the axis at the image centre the
    # nodes mirror each other about it, and a node's pattern is its mirror node's, mirrored
    mirror_u = np.isclose(system.cx, (system.width - 1) / 2.0)
    mirror_v = np.isclose(system.cy, (system.height - 1) / 2.0)
    # the window is PUPIL_SAMPLES * 2 lambda N wide; split it finely enough for the pixels
    window_mm = 2.0 * PUPIL_SAMPLES * REFERENCE_NM * 1e-6 * system.working_f_number
    fft = max(FFT_SAMPLES, scipy.fft.next_fast_len(int(np.ceil(SAMPLES_PER_PIXEL * window_mm / system.pixel_pitch_mm))))
    patterns = {}
    for j, v in enumerate(nodes_v):
        for i, u in enumerate(nodes_u):
            jj = len(nodes_v) - 1 - j if mirror_v and v < system.cy else j
            ii = len(nodes_u) - 1 - i if mirror_u and u < system.cx else i
            if (jj, ii) != (j, i):
                continue  # filled from its mirror below
            xs, ys = system.sensor_points(u, v)
            patterns[j, i] = wavefront_psf(system, float(xs), float(ys), REFERENCE_NM, PUPIL_SAMPLES, fft, aberrations=False)
    h = max(_half_width(p.psf, p.dx_mm, spectra, system.pixel_pitch_mm) for p in patterns.values())
    if h > MAX_HALF_WIDTH_PX:
        raise ValueError(f"field diffraction kernel half-width {h} px is over {MAX_HALF_WIDTH_PX} px")
    kernels = np.empty((3, len(nodes_v), len(nodes_u), 2 * h + 1, 2 * h + 1))
    outside = np.empty((3, len(nodes_v), len(nodes_u)))
    for (j, i), p in patterns.items():
        table = _integral_image(p.psf)
        for c, sp in enumerate(spectra):
            kernels[c, j, i], outside[c, j, i] = pixel_kernel(table, p.dx_mm, sp, system.pixel_pitch_mm, h)
    for j in range(len(nodes_v)):
        for i in range(len(nodes_u)):
            if (j, i) in patterns:
                continue
            jj = len(nodes_v) - 1 - j if mirror_v and nodes_v[j] < system.cy else j
            ii = len(nodes_u) - 1 - i if mirror_u and nodes_u[i] < system.cx else i
            k = kernels[:, jj, ii]
            kernels[:, j, i] = k[:, ::-1 if jj != j else 1, ::-1 if ii != i else 1]
            outside[:, j, i] = outside[:, jj, ii]
    kernels.flags.writeable = False
    return FieldPSFs(nodes_u, nodes_v, kernels, outside, spectra, tuple(tiles))


#: kernels of the last few lens systems (a dataset's frames share their lens settings)
_CACHE: dict = {}
CACHE_SIZE = 4


def cached_field_psfs(system, sensitivities, tiles: tuple[int, int]) -> FieldPSFs:
    """:func:`field_psfs`, kept for the last :data:`CACHE_SIZE` (lens settings, pixel grid, channels, tiles)."""
    sens = None if sensitivities is None else (sensitivities.name, sensitivities.wavelengths_nm.tobytes(), sensitivities.curves.tobytes())
    key = (system.prescription.path, system.prescription.sha256, system.f_number, system.focus_distance_m, system.pixel_pitch_mm,
           system.width, system.height, system.cx, system.cy, sens, tuple(tiles))
    if key not in _CACHE:
        if len(_CACHE) >= CACHE_SIZE:
            _CACHE.pop(next(iter(_CACHE)))
        _CACHE[key] = field_psfs(system, sensitivities, tiles)
    return _CACHE[key]


def _hat(nodes: np.ndarray, k: int, x: np.ndarray) -> np.ndarray:
    """The bilinear weight of node ``k`` at positions ``x`` (1 on the node, 0 on its neighbours; clamped outside)."""
    x = np.clip(x, nodes[0], nodes[-1])
    w = np.zeros_like(x)
    if k > 0:
        left = (x >= nodes[k - 1]) & (x <= nodes[k])
        w[left] = (x[left] - nodes[k - 1]) / (nodes[k] - nodes[k - 1])
    if k < len(nodes) - 1:
        right = (x >= nodes[k]) & (x <= nodes[k + 1])
        w[right] = np.maximum(w[right], (nodes[k + 1] - x[right]) / (nodes[k + 1] - nodes[k]))
    if len(nodes) == 1:
        w[:] = 1.0
    return w


def convolve(channel: np.ndarray, fp: FieldPSFs, c: int) -> np.ndarray:
    """One channel (H, W) spread by its field-varying kernels; float64, edges mirrored."""
    image = np.asarray(channel, np.float64)
    h = fp.half_width
    H, W = image.shape
    padded = np.pad(image, h, mode="symmetric")
    out = np.zeros((H + 4 * h, W + 4 * h))
    # pixel coordinates of the padded image's rows and columns (the mirrored border belongs to the edge nodes)
    rows, cols = np.arange(H + 2 * h) - h, np.arange(W + 2 * h) - h
    for j in range(len(fp.nodes_v)):
        wv = _hat(fp.nodes_v, j, rows.astype(float))
        r = np.flatnonzero(wv > 0)
        for i in range(len(fp.nodes_u)):
            wu = _hat(fp.nodes_u, i, cols.astype(float))
            q = np.flatnonzero(wu > 0)
            if r.size == 0 or q.size == 0:
                continue
            r0, r1, c0, c1 = r[0], r[-1] + 1, q[0], q[-1] + 1
            part = padded[r0:r1, c0:c1] * (wv[r0:r1, None] * wu[None, c0:c1])
            if not part.any():
                continue
            out[r0:r1 + 2 * h, c0:c1 + 2 * h] += fftconvolve(part, fp.kernels[c, j, i], mode="full")
    result = out[2 * h:2 * h + H, 2 * h:2 * h + W]
    np.maximum(result, 0.0, out=result)
    return result


def apply(irradiance: np.ndarray, fp: FieldPSFs) -> np.ndarray:
    """Each channel of ``irradiance`` (H, W, 3) spread by its field-varying kernels, (H, W, 3) float64."""
    return np.stack([convolve(irradiance[..., c], fp, c) for c in range(irradiance.shape[-1])], axis=-1)


def describe(fp: FieldPSFs) -> dict:
    """The ``sensor.diffraction`` record of a frame's JSON for field-varying kernels."""
    return {
        "psf": "the exit pupil's diffraction pattern at each node (vignetting included, wavefront error left to the ray trace), "
               "photon-weighted over each channel's wavelengths, integrated over the pixels; bilinear between nodes",
        "tiles": list(fp.tiles),
        "nodes_u": fp.nodes_u.tolist(),
        "nodes_v": fp.nodes_v.tolist(),
        "half_width_px": fp.half_width,
        "energy_tolerance": ENERGY_TOLERANCE,
        "energy_outside_max": float(fp.energy_outside.max()),
        "edges": "mirrored (numpy.pad symmetric)",
    }
