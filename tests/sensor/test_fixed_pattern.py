"""Fixed-pattern noise (render.sensor.noise): PRNU and DSNU statistics and what the pattern depends on.

Reference: the statistics of N independent standard normals. Over the
N = 96 x 64 = 6144 pixels used here the sample mean of a pattern of sigma s
scatters by s / sqrt(N) = 0.0128 s and the sample standard deviation by
s / sqrt(2 N) = 0.009 s; the tolerances are 4 of those standard errors
(a false failure about once in 16 000 runs per check). The correlation of two
independent patterns scatters by 1 / sqrt(N) = 0.0128.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from render.sensor.config import SensorCfg
from render.sensor.noise import fixed_pattern

H, W = 64, 96
N = H * W
SIGMAS = 4.0


def test_prnu_and_dsnu_have_the_configured_amplitudes():
    s = SensorCfg(prnu=0.02, dsnu_e=1.5, fpn_seed=11)
    gain, offset = fixed_pattern(s, H, W)
    assert gain.shape == offset.shape == (H, W) and gain.dtype == offset.dtype == np.float32
    print(f"PRNU: mean gain {gain.mean():.5f} (1 +- {SIGMAS * 0.02 / np.sqrt(N):.5f}), sd {gain.std():.5f} "
          f"(0.02 +- {SIGMAS * 0.02 / np.sqrt(2 * N):.5f}); DSNU: mean {offset.mean():+.4f} e, sd {offset.std():.4f} e (1.5)")
    assert abs(gain.mean() - 1.0) < SIGMAS * 0.02 / np.sqrt(N)
    assert abs(gain.std() - 0.02) < SIGMAS * 0.02 / np.sqrt(2 * N)
    assert abs(offset.mean()) < SIGMAS * 1.5 / np.sqrt(N)
    assert abs(offset.std() - 1.5) < SIGMAS * 1.5 / np.sqrt(2 * N)


def test_patterns_are_gaussian_and_uncorrelated():
    """Kolmogorov-Smirnov against the normal distribution, and no gain-offset or neighbour correlation."""
    gain, offset = fixed_pattern(SensorCfg(prnu=0.05, dsnu_e=2.0, fpn_seed=2), H, W)
    z_gain, z_offset = (gain.astype(float) - 1.0) / 0.05, offset.astype(float) / 2.0
    for z in (z_gain, z_offset):
        assert stats.kstest(z.ravel(), "norm").pvalue > 1e-4
        assert abs(np.corrcoef(z[:, 1:].ravel(), z[:, :-1].ravel())[0, 1]) < SIGMAS / np.sqrt(N)  # white: no blur between pixels
    assert abs(np.corrcoef(z_gain.ravel(), z_offset.ravel())[0, 1]) < SIGMAS / np.sqrt(N)


def test_the_pattern_belongs_to_the_camera_not_the_frame():
    """Same fpn_seed and size: the same pattern, whatever else changes; the amplitude scales the same pattern."""
    a = fixed_pattern(SensorCfg(prnu=0.01, dsnu_e=0.5, fpn_seed=7), H, W)
    b = fixed_pattern(SensorCfg(prnu=0.03, dsnu_e=2.0, fpn_seed=7, exposure_s=0.5, read_noise_e=9.0), H, W)
    # the gains are float32 near 1: 1 + prnu z is rounded to 1 ulp of 1.0 (1.2e-7) before 1 is taken off again
    np.testing.assert_allclose(b[0] - 1.0, 3.0 * (a[0] - 1.0), rtol=1e-5, atol=2.5e-7)
    np.testing.assert_allclose(b[1], 4.0 * a[1], rtol=1e-6)
    other = fixed_pattern(SensorCfg(prnu=0.01, dsnu_e=0.5, fpn_seed=8), H, W)
    corr = np.corrcoef(a[0].ravel(), other[0].ravel())[0, 1]
    print(f"correlation of the PRNU patterns of fpn_seed 7 and 8: {corr:+.4f} (limit {SIGMAS / np.sqrt(N):.4f})")
    assert abs(corr) < SIGMAS / np.sqrt(N)
    # another sensor size is another sensor: not a crop of this one's pattern
    crop = fixed_pattern(SensorCfg(prnu=0.01, dsnu_e=0.5, fpn_seed=7), H, W - 1)[0]
    assert abs(np.corrcoef(crop.ravel(), a[0][:, :W - 1].ravel())[0, 1]) < SIGMAS / np.sqrt(N)


def test_gain_is_never_negative_and_zero_amplitudes_are_flat():
    gain, _ = fixed_pattern(SensorCfg(prnu=0.9, fpn_seed=1), H, W)
    assert gain.min() == 0.0  # 1 + 0.9 z < 0 for z < -1.11, ~13 % of the pixels: clipped to 0
    assert np.mean(gain == 0.0) == pytest.approx(stats.norm.cdf(-1 / 0.9), abs=SIGMAS * 0.34 / np.sqrt(N))
    gain, offset = fixed_pattern(SensorCfg(prnu=0.0, dsnu_e=0.0), H, W)
    assert np.all(gain == 1.0) and np.all(offset == 0.0)


def test_a_caller_changing_its_copy_does_not_change_the_camera():
    """The patterns are cached per camera: what one frame does to its arrays must not reach the next frame."""
    s = SensorCfg(prnu=0.01, dsnu_e=1.0, fpn_seed=5)
    gain, offset = fixed_pattern(s, H, W)
    first = gain.copy(), offset.copy()
    gain *= 0.0
    offset += 100.0
    again = fixed_pattern(s, H, W)
    np.testing.assert_array_equal(again[0], first[0])
    np.testing.assert_array_equal(again[1], first[1])
