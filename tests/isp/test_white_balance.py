"""Gray-world white balance (render.isp.white_balance) on synthetic mosaics made by colour-demosaicing.

Reference: colour-demosaicing's own Bayer masks (``masks_CFA_Bayer``) give
each channel's pixels; gray world brings each channel's mean to the green
mean (``g_c = mean_G / mean_c``), then scales so that the smallest gain is 1.
On a textured scene (not a flat field) the balanced channel means are equal.
Tolerance: float64 sums of ~1000 values in another order, 1e-12 relative.
"""

from __future__ import annotations

import colour_demosaicing as cd
import numpy as np
import pytest

from render.isp.white_balance import gains

PATTERNS = ["RGGB", "BGGR", "GRBG", "GBRG"]
CAST = np.array([1.7, 1.0, 0.45])  # a warm light: red strong, blue weak


def scene(shape=(24, 30), seed=0):
    """A grey-world scene (random neutral textures, mean grey) under the CAST light."""
    rng = np.random.default_rng(seed)
    grey = rng.uniform(0.05, 1.0, shape)
    tint = rng.uniform(0.8, 1.2, (*shape, 3))  # some colour in it, neutral on average
    return grey[..., None] * tint * CAST


def reference_gains(mosaic, pattern):
    masks = cd.masks_CFA_Bayer(mosaic.shape, pattern)
    means = np.array([mosaic[m].mean() for m in masks])
    g = means[1] / means
    return g / g.min()


@pytest.mark.parametrize("pattern", PATTERNS)
def test_gray_world_gains_equal_the_definition(pattern):
    mosaic = cd.mosaicing_CFA_Bayer(scene(), pattern)
    ours, ref = gains(mosaic, pattern, "gray_world"), reference_gains(mosaic, pattern)
    print(f"{pattern}: gains {ours} (reference {ref}; the light's inverse cast, normalised: {(1 / CAST) / (1 / CAST).min()})")
    np.testing.assert_allclose(ours, ref, rtol=1e-12)
    assert ours.min() == 1.0 and ours[0] == 1.0  # the strong red is the one left alone, none is dimmed
    # the balanced mosaic is grey on average: all channel means equal
    masks = cd.masks_CFA_Bayer(mosaic.shape, pattern)
    balanced = [(mosaic[m] * g).mean() for m, g in zip(masks, ours)]
    np.testing.assert_allclose(balanced, balanced[1], rtol=1e-12)


@pytest.mark.parametrize("pattern", PATTERNS)
def test_gray_world_undoes_the_cast_of_a_neutral_scene(pattern):
    """Neutral textures constant over each 2x2 block: every channel samples the same greys, so the
    gains are exactly the light's inverse cast, normalised to a smallest gain of 1."""
    grey = np.kron(np.random.default_rng(1).uniform(0.05, 1.0, (12, 15)), np.ones((2, 2)))
    mosaic = cd.mosaicing_CFA_Bayer(grey[..., None] * CAST, pattern)
    expected = (1 / CAST) / (1 / CAST).min()
    ours = gains(mosaic, pattern, "gray_world")
    print(f"{pattern}: gains {ours}, inverse cast {expected}")
    np.testing.assert_allclose(ours, expected, rtol=1e-12)


def test_a_pattern_read_the_wrong_way_gives_other_gains():
    """The pattern matters: RGGB data balanced as BGGR swaps the red and blue gains."""
    mosaic = cd.mosaicing_CFA_Bayer(scene(seed=3), "RGGB")
    right, wrong = gains(mosaic, "RGGB", "gray_world"), gains(mosaic, "BGGR", "gray_world")
    np.testing.assert_allclose(wrong[[2, 1, 0]] / wrong[[2, 1, 0]].min(), right, rtol=1e-12)
    assert not np.allclose(wrong, right, rtol=0.1)


def test_given_gains_none_and_monochrome():
    mosaic = cd.mosaicing_CFA_Bayer(scene(), "RGGB")
    assert gains(mosaic, "RGGB", [2.0, 1.0, 1.5]).tolist() == [2.0, 1.0, 1.5]  # as given, not normalised
    assert gains(mosaic, "RGGB", "none").tolist() == [1.0, 1.0, 1.0]
    assert gains(mosaic.sum() * np.ones((4, 4)), "none", "gray_world").tolist() == [1.0, 1.0, 1.0]


def test_a_black_channel_is_not_balanced():
    """Nothing came through the blue filters: no colour to balance, so no division by zero."""
    image = scene()
    image[..., 2] = 0.0
    assert gains(cd.mosaicing_CFA_Bayer(image, "GRBG"), "GRBG", "gray_world").tolist() == [1.0, 1.0, 1.0]
