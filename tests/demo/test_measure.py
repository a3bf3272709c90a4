"""The pixel measurements of render.demo.measure on pictures drawn here, whose answer is known exactly.

A box-filtered step (each pixel the fraction of its square beyond the edge)
and a box-filtered stripe are integrated by hand: the edge estimator must
give the edge back to float precision at any sub-pixel phase, also under
lighting that changes across the window; the stripe centroid must stay
within its stated bound and be unbiased over phases.
"""

from __future__ import annotations

import numpy as np
import pytest

from render.demo.measure import edge_position, edge_window, fit_line, sagitta, stripe_centre


def box_step(n: int, edge: float, a: float, b: float, slope: float = 0.0) -> np.ndarray:
    """Pixels 0..n-1 of a step from level a to level b at ``edge``, each the mean over its square; times a linear light."""
    i = np.arange(n, dtype=np.float64)
    covered = np.clip(i + 0.5 - edge, 0.0, 1.0)  # fraction of pixel i beyond the edge
    light = 1.0 + slope * (i - n / 2)            # light changes slowly: its mean over a pixel is its centre value
    return (a + (b - a) * covered) * light


@pytest.mark.parametrize("phase", np.linspace(-0.5, 0.5, 11))
@pytest.mark.parametrize("levels", [(0.05, 0.9), (0.9, 0.05)])
def test_edge_position_is_exact_at_any_phase(phase, levels):
    edge = 20.0 + phase
    window = edge_window(edge, edge - 6.0, edge + 6.0)
    assert window is not None
    assert edge_position(box_step(40, edge, *levels), window) == pytest.approx(edge, abs=1e-9)


def test_edge_position_with_lighting_that_changes_across_the_window():
    """Plateau levels are straight lines: a 2 % per pixel light gradient shifts nothing (a constant level would, by ~0.1 px)."""
    edge = 17.3
    window = edge_window(edge, edge - 5.0, edge + 5.0)
    p = box_step(40, edge, 0.05, 0.9, slope=0.02)
    # the light is linear, the product with a step is not exactly: the error is second order in the slope
    assert edge_position(p, window) == pytest.approx(edge, abs=2e-3)


def test_edge_window_needs_a_plateau_pixel_on_each_side():
    assert edge_window(10.0, 9.0, 11.0) is None       # neighbours 1 px away: no whole pixel of plateau
    first, last, left, right = edge_window(10.2, 7.0, 13.0)
    assert first <= left < 10.2 - 0.5 and 10.2 + 0.5 < right <= last


def _stripe(centre: float, width: float, n: int = 60) -> np.ndarray:
    i = np.arange(n, dtype=np.float64)
    lo, hi = centre - width / 2, centre + width / 2
    cover = np.clip(np.minimum(i + 0.5, hi) - np.maximum(i - 0.5, lo), 0.0, None)
    return 0.2 + 0.003 * i + 0.7 * cover  # on a linear background


@pytest.mark.parametrize("width", [0.6, 1.0, 3.3])
def test_stripe_centre_error_is_bounded_and_zero_on_average(width):
    """Off by at most 1/(8 w) px at one phase (render.demo.measure.stripe_centre, Notes), 0 over all phases."""
    errors = []
    for centre in 30.0 + np.linspace(0.0, 1.0, 200, endpoint=False):
        lo, hi = centre - width / 2, centre + width / 2
        u = stripe_centre(_stripe(centre, width), int(centre) - 9, int(centre) + 9, int(lo) - 1, int(hi) + 2)
        errors.append(u - centre)
    errors = np.array(errors)
    assert np.abs(errors).max() <= 1.0 / (8.0 * width) + 1e-9
    assert abs(errors.mean()) < 1e-3
    symmetric = stripe_centre(_stripe(30.0, 3.0), 21, 39, 28, 32)  # both ends on pixel edges: exact
    assert symmetric == pytest.approx(30.0, abs=1e-9)


def test_fit_line():
    x = np.linspace(0, 10, 11)
    a, b, rms = fit_line(x, 0.25 * x - 3.0)
    assert (a, b, rms) == pytest.approx((0.25, -3.0, 0.0), abs=1e-12)


def test_sagitta_sign_and_size():
    """A row bowed by a known parabola; positive when it bulges away from the centre."""
    x = np.linspace(-100, 100, 15)
    bow = 4.0 * (1 - (x / 100) ** 2)                  # 4 px at the middle, 0 at the ends
    top_row = np.stack([x + 320, 40 - bow], axis=1)   # above the centre, bulging upwards: outwards
    assert sagitta(top_row, (320, 240)) == pytest.approx(4.0, abs=1e-9)
    inwards = np.stack([x + 320, 40 + bow], axis=1)
    assert sagitta(inwards, (320, 240)) == pytest.approx(-4.0, abs=1e-9)
    straight = np.stack([x + 320, 40 + 0.1 * x], axis=1)
    assert abs(sagitta(straight, (320, 240))) < 1e-9
