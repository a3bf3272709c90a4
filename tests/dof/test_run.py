"""One panel's table rows (render.dof.run.measure_panel) from an image whose blur is known.

The image is drawn here, not rendered: for every target of the sweep, the
disk of its sharp image (diameter ``2 r fx / z``) convolved with a blur disk
of the thin-lens diameter ``c_px = (f/N) fx |1/z - 1/s_o|`` (written out by
hand in tests/dof/sweep.py), by Monte Carlo (4e5 points per target) binned
into 1-pixel boxes centred on integers, as the renderer's box filter does.
``measure_panel`` must find every target at its depth and give back ``c``
within 1 % where ``c >= 2 px`` (the acceptance range of ``render dof``; noise of
the second moment from 4e5 points ~0.1 %, the box-filter correction, exact
only in the continuum, < 0.5 % there), and within 0.8 px below (nearly sharp:
the pixel-sampling residual of a sharp-edged 2-5 px disk reaches ~0.6 px,
tests/engine/test_thin_lens_render.py).
"""

from __future__ import annotations

import numpy as np
import pytest

from render.dof.plan import plan_sweep, project_px, resolve_targets, source_diameter_px
from render.dof.run import FILES, measure_panel
from tests.dof.sweep import hand_blur_px, loaded

POINTS = 400_000


def draw(setting, targets, rng):
    cam = setting.camera
    img = np.zeros((cam.height, cam.width, 3))
    for t in targets:
        u0, v0 = project_px(cam, t.centre_w)
        z = float(cam.depth(t.centre_w)[0])
        c, d = hand_blur_px(setting.f_number, setting.focus_distance_m, z), source_diameter_px(cam, t)
        shift = np.zeros((2, POINTS))
        for diameter in (c, d):
            r, a = 0.5 * diameter * np.sqrt(rng.random(POINTS)), 2 * np.pi * rng.random(POINTS)
            shift += r * np.cos(a), r * np.sin(a)
        u, v = np.floor(u0 + shift[0] + 0.5).astype(int), np.floor(v0 + shift[1] + 0.5).astype(int)
        for ch, weight in enumerate(t.radiance):  # the colour does not matter: the channels are summed
            np.add.at(img[..., ch], (v, u), weight)
    return img


@pytest.mark.parametrize("panel", [0, 1, 2, 3])
def test_measured_blur_of_a_drawn_panel_is_the_drawn_blur(panel):
    cfg = loaded()
    setting, targets = plan_sweep(cfg)[panel], resolve_targets(cfg)
    rows = measure_panel(setting, draw(setting, targets, np.random.default_rng(panel)), targets)
    assert [r.target for r in rows] == [t.name for t in targets]
    worst = 0.0
    for r, t in zip(rows, targets):
        z = -t.centre_w[2]  # the camera looks along world -z from the origin
        want = hand_blur_px(setting.f_number, setting.focus_distance_m, z)
        assert r.depth_m == pytest.approx(z, rel=1e-12)
        assert r.predicted_blur_px == pytest.approx(want, rel=1e-12)
        assert (r.f_number, r.focus_distance_m, r.coc_px, r.far_m) == (setting.f_number, setting.focus_distance_m, setting.coc_px, setting.far_m)
        if np.isnan(r.measured_blur_px):
            # refused only when the drawn disk does not fit the window between its neighbours
            continue
        if want >= 2.0:
            worst = max(worst, abs(r.measured_blur_px / want - 1))
            assert r.measured_blur_px == pytest.approx(want, rel=0.01), r
        else:
            assert abs(r.measured_blur_px - want) < 0.8, r
    measured = sum(not np.isnan(r.measured_blur_px) for r in rows)
    print(f"panel {panel} (f/{setting.f_number:g}, focus {setting.focus_distance_m:g} m): {measured} of {len(rows)} targets measured, "
          f"largest error where c >= 2 px {worst:.2%} (limit 1 %)")
    assert measured >= len(rows) - 2


def test_output_file_names():
    """The four files of ``render dof`` (README)."""
    assert sorted(FILES.values()) == ["blur_vs_depth.png", "contact_sheet.png", "dof_table.csv", "focus_pull.gif"]
