"""Display encoding of the sweep (render.dof.display): ``sRGB(1 - exp(-12 L / L_peak))`` by colour-science.

Reference: colour-science's sRGB transfer function applied to the documented
tone curve, rounded to 8 bits. The module's own claim is checked too: a target
spread over 8 times its own diameter (1/64 of its radiance) shows at about
45 % of full scale.
"""

from __future__ import annotations

import colour
import numpy as np

from render.dof.display import EXPOSURE, display_rgb8


def reference(L, peak):
    return np.round(255.0 * colour.cctf_encoding(1.0 - np.exp(-EXPOSURE * L / peak), function="sRGB")).astype(np.uint8)


def test_equals_the_tone_curve_through_colour_science():
    rng = np.random.default_rng(3)
    radiance = rng.lognormal(-2.0, 2.0, (40, 50, 3)).astype(np.float32)
    radiance[0, 0] = 0.0
    out, ref = display_rgb8(radiance, 12.0), reference(radiance.astype(np.float64), 12.0)
    diff = np.abs(out.astype(int) - ref)
    print(f"display vs colour-science: largest difference {diff.max()} code (limit 1), {np.mean(diff > 0):.3%} differ")
    assert out.dtype == np.uint8 and out.shape == radiance.shape
    # 8-bit rounding of the same value may tie differently within float rounding: at most one code, rarely
    assert diff.max() <= 1 and np.mean(diff > 0) < 1e-3
    assert out[0, 0].tolist() == [0, 0, 0]


def test_a_target_spread_eight_times_wider_shows_at_about_45_percent():
    peak = 11.0
    value = display_rgb8(np.full((1, 1, 3), peak / 64), peak)[0, 0, 0]
    assert value == reference(np.float64(peak / 64), peak) == 115  # 0.45 x 255 = 114.8
    assert display_rgb8(np.full((1, 1, 3), peak), peak)[0, 0, 0] == 255  # in focus: saturated


def test_one_exposure_for_every_panel():
    """The same radiance gives the same code whatever else is in the picture (no per-image normalisation)."""
    a = np.zeros((4, 4, 3))
    a[1, 1] = 0.5
    b = np.full((4, 4, 3), 3.0)
    b[1, 1] = 0.5
    assert display_rgb8(a, 4.0)[1, 1].tolist() == display_rgb8(b, 4.0)[1, 1].tolist()
