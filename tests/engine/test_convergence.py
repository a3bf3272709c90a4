"""Stratification is kept at every size: noise falls as spp^-0.67, not spp^-0.5.

Mitsuba's own Cornell box (tests/data/mitsuba_cornell_box.toml, the scene
DESIGN.md's sampler figures come from: diffuse walls and boxes, an area
light), 64 x 48, rendered in 6 tiles (a memory budget for bands of 8 rows)
at 16, 64 and 256 spp against a 4096-spp reference. DESIGN.md measured
multijitter at spp^-0.67 and the independent sampler (or passes that restart
the stratification) at spp^-0.49; the issue asks for -0.65 or steeper.
(Glossy materials and a small bright light, as in scenes/cornell_box.toml,
flatten the slope towards -0.5 for any sampler: the stratified sampler's
gain there is a constant factor.) The RMSE over 9216 values scatters by ~2 %, which
moves the fitted slope by ~0.01; the reference's own error (16 % of the
256-spp image's, in quadrature) flattens it by ~0.004.

Negative control: the same 256 samples as 16 passes of 16 (what the old pass
splitting did) give a clearly larger RMSE.
"""

from __future__ import annotations

import numpy as np
import pytest

from render.api import load_config
from render.engine.tiles import peak_bytes
from render.seeds import FrameSeeds
from tests.helpers import ROOT, engine

W, H = 64, 48


@pytest.fixture(scope="module")
def cornell():
    loaded = load_config({
        "scene": {"file": str(ROOT / "tests" / "data" / "mitsuba_cornell_box.toml")},
        "camera": {"width": W, "height": H, "fov_deg": 39.3077, "position": [0.0, 0.0, 3.9], "look_at": [0.0, 0.0, 0.0]},
        "render": {"max_depth": 8, "memory_gb": peak_bytes(W, H, W * 8) / 1e9},
    })
    e = engine(loaded)
    assert e.spec.tiles.count == 6
    seeds = FrameSeeds(5).mitsuba(4)
    reference = e.radiance(e.pass_counts(4096), [seeds[0]]).astype(np.float64)
    return e, seeds, reference


def rmse(a, b) -> float:
    return float(np.sqrt(np.mean((a - b) ** 2)))


def test_noise_falls_as_the_stratified_sampler_allows(cornell):
    e, seeds, reference = cornell
    spps = [16, 64, 256]
    errors = [rmse(e.radiance(e.pass_counts(n), [seeds[1]]), reference) for n in spps]
    slope = float(np.polyfit(np.log(spps), np.log(errors), 1)[0])
    print(f"RMSE {', '.join(f'{n} spp {x:.5f}' for n, x in zip(spps, errors))}: slope {slope:.3f} (limit -0.65)")
    assert slope <= -0.65


def test_splitting_samples_into_passes_loses_stratification(cornell):
    e, seeds, reference = cornell
    one = rmse(e.radiance(e.pass_counts(256), [seeds[2]]), reference)
    split = rmse(e.radiance([16] * 16, FrameSeeds(6).mitsuba(16)), reference)
    print(f"256 spp: one pass RMSE {one:.5f}, 16 passes of 16 {split:.5f} ({split / one:.2f}x)")
    assert split > 1.3 * one  # DESIGN.md: 1.6x at 256 spp on Mitsuba's Cornell box
