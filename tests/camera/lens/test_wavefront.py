"""The wave-optics PSF of a real lens (render.camera.lens.wavefront) against the Airy pattern and rayoptics.

The 50 mm double Gauss stopped to f/8, focused at infinity, on a full-frame
sensor, at 587.56 nm.

* On axis the lens is diffraction limited at f/8 (0.001 waves RMS): the PSF
  must be the Airy pattern of its working f-number (Born & Wolf 8.5.2,
  closed form here): Strehl ratio and first dark ring within 2 % (the
  acceptance figure; the pupil grid's edge and the sampling of the
  profile are good to 0.5 %).
* At 0.9 of the field (21.7 degrees, 0.85 waves RMS of coma and
  astigmatism) the PSF computed by this test from rayoptics' own OPD
  (``RayGrid``: its ray aiming, reference sphere and aperture checks) by
  the Debye integral, summed ray by ray, must have the same second moments
  within 5 % (the acceptance figure). Moments are taken within 50 um of the
  centroid (80 % of the energy): a diffraction PSF's far tail falls as
  r^-3, so its whole second moment depends on the window and on how finely
  each side resolves the vignetted pupil's edge (the two agree to 10 % at
  100 um).
* The PSF is not mirrored: its centroid lies on the side of the geometric
  spot's centroid (rayoptics' rays on the image plane), within 10 % of the
  PSF's tangential width (the energy weighting of the pupil differs at
  second order in the aberrations between the two ray families).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.special import j1

from render.camera.lens.read import read_prescription
from render.camera.lens.system import LensSystem
from render.camera.lens.wavefront import wavefront_psf
from tests.camera.lens import rayoptics_ref
from tests.helpers import ROOT

LENS = ROOT / "lenses" / "double_gauss_50mm.zmx"
D_NM = rayoptics_ref.D_NM
F_NUMBER = 8.0


@pytest.fixture(scope="module")
def system():
    return LensSystem.build(read_prescription(LENS), F_NUMBER, math.inf, 0.02, 1800, 1200)


def _radial_profile(psf, dx_mm):
    n = psf.shape[0]
    row = psf[n // 2, n // 2:]
    return row, np.arange(row.size) * dx_mm


def test_on_axis_psf_is_the_airy_pattern(system):
    w = wavefront_psf(system, 0.0, 0.0, D_NM, pupil_samples=128, fft_samples=2048)
    assert w.strehl == pytest.approx(1.0, abs=0.02)
    lam_mm, N = D_NM * 1e-6, system.working_f_number
    row, r = _radial_profile(w.psf, w.dx_mm)
    i = int(np.argmax(np.diff(row) > 0))  # the first minimum, refined by a parabola through its neighbours
    y0, y1, y2 = row[i - 1:i + 2]
    ring = (i + 0.5 * (y0 - y2) / (y0 - 2 * y1 + y2)) * w.dx_mm
    assert ring == pytest.approx(1.2197 * lam_mm * N, rel=0.02)
    # the profile's shape against (2 J1(x) / x)^2, normalised at the peak, inside the second ring
    x = np.pi * r[1:] / (lam_mm * N)
    airy = (2 * j1(x) / x) ** 2
    inside = x < 7.0156
    assert np.max(np.abs(row[1:][inside] / row[0] - airy[inside])) < 0.02
    # 80 % of the energy inside x = 2.8178 (1 - J0^2 - J1^2 = 0.8, Born & Wolf 8.5 (22))
    assert w.encircled_radius_mm(0.8) == pytest.approx(2.8178 * lam_mm * N / np.pi, rel=0.02)


def _moments(psf, dx_mm, radius_mm):
    n = psf.shape[0]
    c = (np.arange(n) - n // 2) * dx_mm
    x, y = np.meshgrid(c, c)
    w = psf / psf.sum()
    mx, my = (w * x).sum(), (w * y).sum()
    w = np.where(np.hypot(x - mx, y - my) <= radius_mm, w, 0.0)
    mx, my = (w * x).sum() / w.sum(), (w * y).sum() / w.sum()
    return (w * (x - mx) ** 2).sum() / w.sum(), (w * (y - my) ** 2).sum() / w.sum(), mx, my


def _reference_psf(wf, dx_mm, n, lam_mm):
    """The Debye integral over rayoptics' pupil grid: each ray an equal share of the entrance pupil's light.

    Over a uniform grid of entrance-pupil coordinates the amplitude per
    sample is ``sqrt(|d(L, M) / d(pupil)|)`` (energy conservation), from a
    quadratic fit of the Debye directions over the grid.
    """
    px, py = wf.pupil.T
    L, M = wf.direction[:, 0], wf.direction[:, 1]
    basis = np.stack([np.ones_like(px), px, py, px * px, px * py, py * py], axis=1)
    cl = np.linalg.lstsq(basis, L, rcond=None)[0]
    cm = np.linalg.lstsq(basis, M, rcond=None)[0]
    jac = np.abs((cl[1] + 2 * cl[3] * px + cl[4] * py) * (cm[2] + cm[4] * px + 2 * cm[5] * py)
                 - (cl[2] + cl[4] * px + 2 * cl[5] * py) * (cm[1] + 2 * cm[3] * px + cm[4] * py))
    c = (np.arange(n) - n // 2) * dx_mm
    phase = np.sqrt(jac) * np.exp(2j * np.pi * wf.opd_waves)
    # light arriving along (L, M) at offset (x, y): its path grows by L x + M y
    ex = np.exp(2j * np.pi * np.outer(c, L) / lam_mm)
    ey = np.exp(2j * np.pi * np.outer(c, M) / lam_mm)
    return np.abs((ey * phase) @ ex.T) ** 2


@pytest.fixture(scope="module")
def field_09(system):
    r = 0.9 * system.field_radius_mm
    angle = math.degrees(float(system.chief_field_angle(D_NM, [r])[0]))
    ours = wavefront_psf(system, 0.0, r, D_NM, pupil_samples=128, fft_samples=1024)
    wf = rayoptics_ref.wavefront(str(LENS), F_NUMBER, angle, D_NM, num_rays=64)
    # rayoptics puts the image of the field at +y, as ours is at +y: same orientation
    assert wf.image_point[1] == pytest.approx(r, abs=1e-3)
    ref = _reference_psf(wf, ours.dx_mm, ours.psf.shape[0], D_NM * 1e-6)
    return ours, ref, wf


def test_off_axis_second_moments_match_rayoptics(field_09):
    ours, ref, _ = field_09
    sxx, syy, _, _ = _moments(ours.psf, ours.dx_mm, 0.05)
    rxx, ryy, _, _ = _moments(ref, ours.dx_mm, 0.05)
    assert sxx == pytest.approx(rxx, rel=0.05)
    assert syy == pytest.approx(ryy, rel=0.05)
    assert syy > 10 * sxx  # the tangential flare: the comparison is of a strongly aberrated PSF


def test_off_axis_psf_is_not_mirrored(field_09):
    ours, _, wf = field_09
    n = ours.psf.shape[0]
    c = (np.arange(n) - n // 2) * ours.dx_mm
    centroid_y = float((ours.psf * c[:, None]).sum())
    geometric_y = float(wf.image_points[:, 1].mean() - wf.image_point[1])
    _, syy, _, _ = _moments(ours.psf, ours.dx_mm, 0.05)
    assert geometric_y > 3e-3  # coma throws the spot outwards by several um
    assert centroid_y == pytest.approx(geometric_y, abs=0.1 * math.sqrt(syy))
