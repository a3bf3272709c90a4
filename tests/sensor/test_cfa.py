"""Colour filter array layout and the noise-free sensor chain against independent references."""

from __future__ import annotations

import math

import colour_demosaicing
import numpy as np
import pytest
import scipy.constants as const

from render.camera.model import CameraModel
from render.seeds import FrameSeeds
from render.sensor import cfa
from render.sensor.config import SensorCfg
from render.sensor.model import simulate

PATTERNS = ["RGGB", "BGGR", "GRBG", "GBRG"]
BAND_CENTRES_M = np.array([650e-9, 550e-9, 450e-9])  # documented photon wavelengths of R, G, B


@pytest.mark.parametrize("pattern", PATTERNS)
@pytest.mark.parametrize("shape", [(6, 8), (7, 9)])  # odd sizes: the pattern must not wrap
def test_mosaic_equals_colour_demosaicing(pattern, shape):
    image = np.random.default_rng(3).uniform(0, 1, (*shape, 3))
    ours = cfa.mosaic(image, pattern)
    ref = colour_demosaicing.mosaicing_CFA_Bayer(image, pattern)
    np.testing.assert_array_equal(ours, ref)


@pytest.mark.parametrize("pattern", PATTERNS)
def test_offsets_match_masks(pattern):
    masks = colour_demosaicing.masks_CFA_Bayer((5, 6), pattern)
    ours = np.full((5, 6), -1)
    for dy, dx, ch in cfa.offsets(pattern):
        ours[dy::2, dx::2] = ch
    for ch, mask in enumerate(masks):
        np.testing.assert_array_equal(ours == ch, mask)


def camera(W, H, fx=50.0, fy=60.0, cx=None, cy=None, skew=0.0):
    cx = (W - 1) / 2 if cx is None else cx
    cy = (H - 1) / 2 if cy is None else cy
    K = np.array([[fx, skew, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
    return CameraModel("pinhole", W, H, K, np.zeros(8), np.eye(3), np.zeros(3))


def photoelectrons(radiance, cam, s, t):
    """Textbook camera equation: mean photoelectrons of each band at every pixel, (H, W, 3) float64."""
    K = cam.K
    v, u = np.mgrid[0:cam.height, 0:cam.width].astype(float)
    y = (v - K[1, 2]) / K[1, 1]
    x = (u - K[0, 2] - K[0, 1] * y) / K[0, 0]
    cos_theta = 1.0 / np.sqrt(1.0 + x * x + y * y)
    E = math.pi * radiance * s.lens_transmittance / (4.0 * s.f_number ** 2) * (cos_theta ** 4)[..., None]
    photons = E * (s.pixel_pitch_um * 1e-6) ** 2 * t * BAND_CENTRES_M / (const.h * const.c)
    return s.quantum_efficiency * photons


def to_dn(photo_e, s, t):
    """EMVA linear model without noise: dark current, full well, gain, black level, ADC."""
    electrons = np.minimum(photo_e + s.dark_current_e_per_s * t, s.full_well_e)
    return np.clip(np.round(s.system_gain_dn_per_e * electrons + s.black_level_dn), 0, 2 ** s.bit_depth - 1)


@pytest.mark.parametrize("pattern", PATTERNS + ["none"])
def test_noise_free_raw_is_the_camera_equation_through_the_cfa(pattern):
    H, W = 30, 37
    s = SensorCfg(noise=False, cfa=pattern, f_number=2.0, exposure_s=0.004, lens_transmittance=0.9,
                  dark_current_e_per_s=300.0, full_well_e=20000.0, bit_depth=14, system_gain_dn_per_e=0.7)
    rng = np.random.default_rng(5)
    radiance = rng.uniform(0.0, 3.0, (H, W, 3)).astype(np.float32)
    radiance[:3, :3] = 20.0  # some pixels beyond full well
    cam = camera(W, H, cx=20.0, cy=12.0, skew=3.0)
    raw = simulate(radiance, cam, s, FrameSeeds(0).noise_rng()).raw
    e = photoelectrons(radiance.astype(float), cam, s, s.exposure_s)
    if pattern == "none":  # a filterless pixel collects the photons of all three bands
        ref = to_dn(e.sum(axis=2), s, s.exposure_s)
    else:
        ref = colour_demosaicing.mosaicing_CFA_Bayer(to_dn(e, s, s.exposure_s), pattern)
    diff = np.abs(raw.astype(float) - ref)
    print(f"{pattern}: raw vs camera equation through the CFA: largest difference {diff.max():.0f} DN (limit 1), "
          f"{np.mean(diff == 0):.2%} exact (limit > 99 %)")
    # the sensor computes in float32 (relative error ~1e-7 of ~1e4 DN): a value
    # within 1e-3 DN of a rounding boundary may round the other way
    assert diff.max() <= 1
    assert np.mean(diff == 0) > 0.99
    assert np.any(raw == round(s.black_level_dn + s.system_gain_dn_per_e * s.full_well_e))  # clipped pixels present
    assert raw.dtype == np.uint16
