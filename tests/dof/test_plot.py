"""Blur against depth (render.dof.plot): the curves are the thin-lens formula, the markers the measurements.

Reference: ``c_px = (f/N) fx |1/z - 1/s_o|`` written out by hand
(tests/dof/sweep.py) at the plotted depths, and the rows given to the plot.
"""

from __future__ import annotations

import numpy as np
import pytest

from render.dof.plan import plan_sweep
from render.dof.plot import MEASURED, PREDICTED, blur_plot_figure
from render.dof.table import DofRow
from tests.dof.sweep import hand_blur_px, loaded

DEPTHS = [0.6, 1.0, 2.0, 8.0]


def rows_for(settings):
    """Rows with a made-up measurement (10 % above the prediction), so markers and curves can be told apart."""
    out = []
    for s in settings:
        for z in DEPTHS:
            c = float(s.predicted_blur_px(z))
            out.append(DofRow(s.f_number, s.focus_distance_m, z, c, 1.1 * c, f"t{z}", 4.5, s.coc_px, s.hyperfocal_m, s.near_m, s.far_m))
    return out


@pytest.fixture(scope="module")
def figure():
    cfg = loaded()
    settings = plan_sweep(cfg)
    return blur_plot_figure(settings, rows_for(settings), cfg.dof.f_numbers, cfg.dof.focus_distances_m), settings


def test_one_axes_per_focus_distance_with_a_curve_and_markers_per_f_number(figure):
    fig, _ = figure
    assert len(fig.axes) == 2
    for ax in fig.axes:
        labels = [line.get_label() for line in ax.get_lines()]
        assert sorted(lab for lab in labels if lab.endswith(PREDICTED)) == ["f/2.8 thin lens", "f/8 thin lens"]
        assert sorted(lab for lab in labels if lab.endswith(MEASURED)) == ["f/2.8 measured", "f/8 measured"]
        assert ax.get_xscale() == "log"


def test_curves_are_the_thin_lens_formula(figure):
    fig, settings = figure
    worst = 0.0
    for ax, s_o in zip(fig.axes, (1.0, 4.0)):
        for N in (2.8, 8.0):
            (curve,) = [line for line in ax.get_lines() if line.get_label() == f"f/{N:g} {PREDICTED}"]
            z, c = (np.asarray(a, float) for a in curve.get_data())
            ref = np.array([hand_blur_px(N, s_o, zi) for zi in z])
            worst = max(worst, np.max(np.abs(c - ref)))
            assert z.min() < min(DEPTHS) and z.max() > max(DEPTHS)  # the curve spans the targets
            assert c.min() == pytest.approx(0.0, abs=0.05 * c.max())  # it dips to zero at the focus distance
    print(f"plotted curve vs hand thin-lens formula: largest difference {worst:.1e} px (limit 1e-9)")
    assert worst < 1e-9


def test_markers_are_the_measured_rows(figure):
    fig, settings = figure
    for ax, s_o in zip(fig.axes, (1.0, 4.0)):
        for N in (2.8, 8.0):
            (markers,) = [line for line in ax.get_lines() if line.get_label() == f"f/{N:g} {MEASURED}"]
            z, c = (np.asarray(a, float) for a in markers.get_data())
            assert z.tolist() == DEPTHS
            np.testing.assert_allclose(c, [1.1 * hand_blur_px(N, s_o, zi) for zi in DEPTHS], rtol=1e-12)
        # the focus distance (dashed) and the circle of confusion (dotted) are marked
        styles = {line.get_label(): (line.get_xdata(), line.get_ydata()) for line in ax.get_lines()}
        assert styles["focus distance"][0][0] == s_o
        assert styles["circle of confusion"][1][0] == pytest.approx(1.0)
