"""The wave-optics PSF of a real lens at one sensor point: the exit pupil's wavefront from the trace, then an FFT.

A point of the plane in focus images to a sensor point ``P``. By
reciprocity the optical path of every ray between the two is the same in
both directions, so the rays are traced from ``P`` (the way the renderer
traces them, :meth:`LensSystem.trace_from_sensor`) on a uniform grid of
sensor-side direction cosines ``(L, M)`` (``L`` along the lens's ``x``) and
their optical path length (OPL, ``sum n_k t_k``) summed surface by surface.
The wave aberration of a ray is its OPL to the object-side reference
surface (the sphere centred on the chief ray's object point through the
chief ray's point on the first surface; a plane normal to the chief ray for
focus at infinity) minus the chief ray's: the wavefront error referred to
the chief ray's image point, as in rayoptics (``wave_abr_full_calc``) and
Zemax.

**PSF** (Debye integral, Born & Wolf 8.8): the amplitude at ``P + (x, y)`` in
the sensor plane is the sum over the pupil of ``A exp(i k (W - L x - M y))``
(the light arrives along ``-(L, M)``),
``k = 2 pi / lambda``, where ``A`` is 0 for a ray stopped by a clear
aperture (vignetting shapes the pupil) and otherwise the amplitude of
:func:`_amplitude` (uniform light over the entrance pupil), so with the
direction-cosine step ``dL`` and an FFT of ``N`` samples the PSF is sampled
every ``lambda / (N dL)`` in ``x`` and ``y`` of the sensor plane, exactly,
however oblique the chief ray (the Debye approximation: the PSF much
smaller than the distance to the exit pupil).

Sampling: the pupil grid is :data:`PUPIL_SAMPLES` across (doubled until the
wavefront changes by less than a quarter wave between neighbours), padded
to :data:`FFT_SAMPLES`; so the PSF window is ``FFT_SAMPLES / PUPIL_SAMPLES``
times the Airy's ``lambda / dL_pupil`` scale (``2 lambda N`` per pupil
width at working f-number ``N``).

For an aberration-free circular pupil this is the Airy pattern of
:mod:`render.sensor.diffraction` (Strehl 1, first dark ring at ``1.2197
lambda N``): the special case the tests check first.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.fft

from .system import LensSystem, _unit
from .trace import trace

#: pupil samples across the direction-cosine box the passing rays span (before refinement)
PUPIL_SAMPLES = 64
#: most pupil samples the refinement may ask for
MAX_PUPIL_SAMPLES = 512
#: FFT length (the pupil is zero-padded to it)
FFT_SAMPLES = 512
#: coarse grid that finds the box of the rays that pass
_COARSE = 33


@dataclass(frozen=True)
class WavefrontPSF:
    """The PSF at one sensor point and wavelength.

    Attributes
    ----------
    psf : ndarray, shape (N, N)
        Irradiance per sample, summing to 1; ``psf[i, j]`` is at sensor-plane
        offset ``x = (j - N // 2) dx``, ``y = (i - N // 2) dx`` from the
        chief ray's point (lens coordinates: ``x`` and ``y`` of the lens).
    dx_mm : float
        Sample spacing on the sensor plane.
    strehl : float
        Peak of the PSF at the chief ray's point over the aberration-free
        peak of the same pupil: ``|mean(A e^{i k W})|^2 / mean(A)^2``.
    rms_wavefront_waves : float
        RMS of ``W`` over the pupil (piston removed), in waves.
    pupil_samples : int
        Samples across the pupil grid.
    max_step_waves : float
        Largest change of the wavefront between neighbouring pupil samples.
        Above half a wave some light would land outside the PSF's window
        (its transverse aberration exceeds half the window) and wrap around:
        :attr:`sampled` is then false.
    """

    psf: np.ndarray
    dx_mm: float
    strehl: float
    rms_wavefront_waves: float
    pupil_samples: int
    max_step_waves: float

    @property
    def sampled(self) -> bool:
        """The pupil grid resolves the wavefront (:attr:`max_step_waves` at most 0.5): the PSF holds all its light."""
        return self.max_step_waves <= 0.5

    def encircled_radius_mm(self, fraction: float) -> float:
        """Radius about the centroid that holds ``fraction`` of the PSF's energy (mm; interpolated between samples)."""
        n = self.psf.shape[0]
        c = (np.arange(n) - n // 2) * self.dx_mm
        x, y = np.meshgrid(c, c)
        w = self.psf / self.psf.sum()
        r = np.hypot(x - (w * x).sum(), y - (w * y).sum()).ravel()
        order = np.argsort(r)
        return float(np.interp(fraction, np.cumsum(w.ravel()[order]), r[order]))

    def moments_mm2(self, radius_mm: float | None = None) -> tuple[float, float, float]:
        """Centred second moments ``(s_xx, s_yy, s_xy)`` (mm^2), within ``radius_mm`` of the centroid if given.

        A diffraction PSF's tails fall as ``r^-3``, so its second moment grows
        with the window: compare moments over the same radius.
        """
        n = self.psf.shape[0]
        c = (np.arange(n) - n // 2) * self.dx_mm
        x, y = np.meshgrid(c, c)
        w = self.psf
        mx, my = (w * x).sum() / w.sum(), (w * y).sum() / w.sum()
        if radius_mm is not None:
            w = np.where(np.hypot(x - mx, y - my) <= radius_mm, w, 0.0)
            mx, my = (w * x).sum() / w.sum(), (w * y).sum() / w.sum()
        s = w.sum()
        return (float((w * (x - mx) ** 2).sum() / s), float((w * (y - my) ** 2).sum() / s),
                float((w * (x - mx) * (y - my)).sum() / s))


def _optical_paths(system: LensSystem, xs: float, ys: float, L: np.ndarray, M: np.ndarray, wavelength_nm: float):
    """Rays from sensor point ``(xs, ys)`` along sensor-side direction cosines ``(L, M)``: last point, direction, OPL, ok."""
    n = system.indices(wavelength_nm)
    zs = system.sensor_z_mm
    N = -np.sqrt(np.maximum(1.0 - L * L - M * M, 0.0))  # towards the lens (-z)
    p0 = (np.full_like(L, xs), np.full_like(L, ys), np.full_like(L, zs))
    record: list = []
    with np.errstate(all="ignore"):  # rays that miss a surface run to NaN; ok marks them
        p, d, ok = trace(p0, (L, M, N), system.surfaces, n, system.refracting, reverse=True, record=record)
    points = [p0, *record]
    opl = np.zeros_like(L)
    count = len(system.surfaces)
    for j in range(count):  # segment j runs from points[j] to points[j + 1], in the medium after surface count - 1 - j
        seg = np.sqrt(sum((b - a) ** 2 for a, b in zip(points[j], points[j + 1])))
        opl = opl + n[count - j] * seg
    ok = np.asarray(ok, bool) & np.isfinite(opl) & np.isfinite(d[2])
    return p, d, opl, ok, n[0]


def _to_reference(system: LensSystem, p, d, chief_p, chief_d, n_object: float):
    """Optical path from each ray's point on the first surface to the object-side reference surface, and where it lands.

    Returns
    -------
    opl : ndarray
    at : ndarray, shape (..., 3)
        The ray's point on the reference surface (mm).
    """
    dist = system.object_distance_mm
    q = np.stack(p, axis=-1)
    u = np.stack(d, axis=-1)
    cq, cu = np.asarray(chief_p, float), np.asarray(chief_d, float)
    if not math.isfinite(dist):  # a plane through the chief ray's point, normal to it
        with np.errstate(all="ignore"):
            t = ((cq - q) @ cu) / (u @ cu)
        return n_object * t, q + u * t[..., None]
    # the chief ray's object point: where it meets the plane in focus, z = -dist
    centre = cq + cu * ((-dist - cq[2]) / cu[2])
    radius = np.linalg.norm(centre - cq)
    w = q - centre
    b = np.einsum("...k,...k->...", u, w)
    c = np.einsum("...k,...k->...", w, w) - radius * radius
    with np.errstate(all="ignore"):
        root = np.sqrt(np.maximum(b * b - c, 0.0))
    t1, t2 = -b - root, -b + root
    t = np.where(np.abs(t1) < np.abs(t2), t1, t2)
    return n_object * t, q + u * t[..., None]


def _amplitude(at: np.ndarray, chief_d: np.ndarray, ok: np.ndarray) -> np.ndarray:
    """The pupil amplitude on the direction-cosine grid: ``sqrt(|d xi / d(L, M)|)``, normalised to mean 1.

    The light entering the lens is uniform over the reference surface's
    transverse coordinates ``xi`` (a plane wave, or a point's wave over its
    sphere); the grid is uniform in ``(L, M)``, so energy conservation,
    ``|a|^2 dL dM = d xi``, gives each sample the square root of the
    Jacobian. Its derivatives come from a quadratic fit of ``xi`` over the
    grid of passing rays (smooth; finite differences fail at the pupil's edge).
    """
    u = chief_d / np.linalg.norm(chief_d)
    e1 = np.cross(u, [0.0, 1.0, 0.0] if abs(u[1]) < 0.9 else [1.0, 0.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(u, e1)
    n = ok.shape[0]
    j, i = np.meshgrid(np.arange(n, dtype=float), np.arange(n, dtype=float))
    j, i = (j - n / 2) / n, (i - n / 2) / n
    basis = np.stack([np.ones_like(j), j, i, j * j, j * i, i * i], axis=-1)
    pts = np.nan_to_num(at)
    c1 = np.linalg.lstsq(basis[ok], pts[ok] @ e1, rcond=None)[0]
    c2 = np.linalg.lstsq(basis[ok], pts[ok] @ e2, rcond=None)[0]

    def grad(c):
        return c[1] + 2 * c[3] * j + c[4] * i, c[2] + c[4] * j + 2 * c[5] * i

    (a, b), (c, d) = grad(c1), grad(c2)
    amp = np.sqrt(np.abs(a * d - b * c))
    return amp / amp[ok].mean()


def _chief_direction(system: LensSystem, xs: float, ys: float, wavelength_nm: float) -> tuple[float, float]:
    """Sensor-side direction cosines of the chief ray from ``(xs, ys)`` (through the stop's centre)."""
    r = math.hypot(xs, ys)
    aim = float(system.chief_aim_at(wavelength_nm, np.array([r]))[0])
    c, s = (xs / r, ys / r) if r > 0 else (1.0, 0.0)
    d = _unit(np.array(aim * c - xs), np.array(aim * s - ys), np.array(system.rear_z_mm - system.sensor_z_mm))
    return float(d[0]), float(d[1])


def _pupil_box(system: LensSystem, xs: float, ys: float, wavelength_nm: float):
    """The box of sensor-side direction cosines of the rays from ``(xs, ys)`` that pass every aperture."""
    rear = system.prescription.surfaces[-1].semi_diameter_mm
    g = np.linspace(-rear, rear, _COARSE)
    xr, yr = np.meshgrid(g, g)
    d = _unit(xr - xs, yr - ys, np.full_like(xr, system.rear_z_mm - system.sensor_z_mm))
    _, _, _, ok, _ = _optical_paths(system, xs, ys, d[0], d[1], wavelength_nm)
    if not ok.any():
        raise ValueError(f"no ray from the sensor point ({xs:.3f}, {ys:.3f}) mm passes every clear aperture")
    L, M = d[0][ok], d[1][ok]
    step = (d[0].max() - d[0].min()) / (_COARSE - 1)  # grow by a coarse cell: every passing ray is inside
    return L.min() - step, L.max() + step, M.min() - step, M.max() + step


def wavefront_psf(system: LensSystem, xs_mm: float, ys_mm: float, wavelength_nm: float,
                  pupil_samples: int = PUPIL_SAMPLES, fft_samples: int = FFT_SAMPLES, aberrations: bool = True) -> WavefrontPSF:
    """The PSF at sensor point ``(xs_mm, ys_mm)`` (lens coordinates) and one wavelength.

    Parameters
    ----------
    system : LensSystem
        The lens, stopped and focused.
    xs_mm, ys_mm : float
        The sensor point (:meth:`LensSystem.sensor_points` of a pixel).
    wavelength_nm : float
    pupil_samples : int
        Initial samples across the pupil (refined up to
        :data:`MAX_PUPIL_SAMPLES` while the wavefront steps by more than a
        quarter wave between neighbours).
    fft_samples : int
        FFT length; at least twice the pupil samples.
    aberrations : bool
        False: the wavefront error is left out (``W = 0``), so the PSF is
        the diffraction of the pupil's shape alone (vignetting included),
        the part the ray-traced render lacks (:mod:`render.sensor.field_psf`);
        the grid is then not refined.

    Returns
    -------
    WavefrontPSF
    """
    lam_mm = wavelength_nm * 1e-6
    L0, L1, M0, M1 = _pupil_box(system, xs_mm, ys_mm, wavelength_nm)
    cl, cm = _chief_direction(system, xs_mm, ys_mm, wavelength_nm)
    cp, cd, copl, cok, n_obj = _optical_paths(system, xs_mm, ys_mm, np.array([cl]), np.array([cm]), wavelength_nm)
    chief_p = np.array([a[0] for a in cp])
    chief_d = np.array([a[0] for a in cd])
    chief_opl = float(copl[0])
    half = max(L1 - L0, M1 - M0) / 2.0
    centre_l, centre_m = (L0 + L1) / 2.0, (M0 + M1) / 2.0
    n = int(pupil_samples)
    while True:
        step = 2.0 * half / n
        g = (np.arange(n) - (n - 1) / 2.0) * step
        L, M = np.meshgrid(centre_l + g, centre_m + g)
        p, d, opl, ok, _ = _optical_paths(system, xs_mm, ys_mm, L, M, wavelength_nm)
        to_ref, at = _to_reference(system, p, d, chief_p, chief_d, n_obj)
        total = opl + to_ref
        chief_total = chief_opl + float(_to_reference(system, tuple(np.array([v]) for v in chief_p),
                                                      tuple(np.array([v]) for v in chief_d), chief_p, chief_d, n_obj)[0][0])
        ok = ok & np.isfinite(total)
        W = np.where(ok, total - chief_total, 0.0) / lam_mm if aberrations else np.zeros_like(total)  # waves
        both_x, both_y = ok[:, 1:] & ok[:, :-1], ok[1:, :] & ok[:-1, :]
        jump = max(np.abs(np.diff(W, axis=1))[both_x].max(initial=0.0), np.abs(np.diff(W, axis=0))[both_y].max(initial=0.0))
        if jump <= 0.25 or 2 * n > MAX_PUPIL_SAMPLES:
            break
        n *= 2
    a = np.where(ok, _amplitude(at, chief_d, ok), 0.0)
    nfft = max(int(fft_samples), 2 * n)
    field = np.zeros((nfft, nfft), complex)
    field[:n, :n] = a * np.exp(2j * np.pi * W)
    # the light arriving at offset (x, y) of the sensor plane comes along -(L, M): its path there is the path to P
    # minus L x + M y, so the amplitude is the sum over the grid of a exp(i k (W - L x - M y)); with x = j dx,
    # dx = lambda / (nfft dL), that is a forward FFT (the grid's own offset only multiplies it by a phase)
    amp = np.fft.fftshift(scipy.fft.fft2(field))
    psf = np.abs(amp) ** 2
    psf /= psf.sum()
    strehl = float(np.abs((a * np.exp(2j * np.pi * W)).sum()) ** 2 / a.sum() ** 2)
    w = W[ok]
    rms = float(np.sqrt(np.mean((w - w.mean()) ** 2)))
    return WavefrontPSF(psf, lam_mm / (nfft * step), strehl, rms, n, float(jump))
