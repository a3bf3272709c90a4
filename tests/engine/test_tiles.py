"""Tiles: the plan follows the memory budget only, and a tiled image is the same image.

A tiled render must agree with a one-tile render of the same scene within
Monte Carlo noise: the z-test of ``test_builtin_equivalence.py`` (4 x 4
blocks, k = 4 independent renders per side, accepted at mean z^2 <= 1.4 and
max |z| <= 6; see there for why these bounds are ~5 sigma). A tile that is
offset wrongly (the negative control: the tile origin shifted by one pixel)
fails it.
"""

from __future__ import annotations

import numpy as np
import pytest

from render.api import load_config
from render.engine.tiles import MAX_SAMPLES_PER_LAUNCH, TilePlan, peak_bytes, plan_tiles, tile_seed
from render.errors import KeyedError
from render.seeds import FrameSeeds
from tests.engine.test_builtin_equivalence import MAX_ABS_Z, MAX_MEAN_Z2
from tests.helpers import ROOT, block_z, engine

W, H, SPP, K, BLOCK = 64, 48, 16, 4, 4


def test_one_tile_when_the_image_fits():
    assert plan_tiles(640, 480, 64, 4.0) == TilePlan(640, 480, 640, 480)


def test_bands_are_balanced_and_cover_the_image():
    # room for 60.5 rows of 400 px: 100 rows take 2 bands, balanced to 50 rows each (not 60 + 40)
    assert plan_tiles(400, 100, 4, peak_bytes(400, 100, int(60.5 * 400)) / 1e9) == TilePlan(400, 50, 400, 100)
    # room for 10.5 rows of 4000 px: 3000 rows in 300 bands of 10; 7 rows of 1000 px: 143 bands of 7, the last padded by 1
    assert plan_tiles(4000, 3000, 4, peak_bytes(4000, 3000, int(10.5 * 4000)) / 1e9).count == 300
    plan = plan_tiles(4000, 1000, 4, peak_bytes(4000, 1000, 7 * 4000) / 1e9)
    assert (plan.width, plan.height, plan.count) == (4000, 7, 143)
    covered = np.zeros((1000, 4000), int)
    for x0, y0 in plan.origins():
        rows, cols, tile_rows, tile_cols = plan.crop(x0, y0)
        covered[rows, cols] += 1
        assert tile_rows.stop <= plan.height and tile_cols.stop <= plan.width
    assert np.all(covered == 1)


def test_runs_of_one_row_when_a_row_does_not_fit():
    plan = plan_tiles(5000, 10, 4, peak_bytes(5000, 10, 1200) / 1e9)
    assert (plan.height, plan.width, plan.columns) == (1, 1000, 5)


def test_the_wavefront_limit_splits_the_image():
    plan = plan_tiles(4000, 3000, 1024, 1e6)  # plenty of memory: 2^31 samples per launch decide
    assert plan.width * plan.height * 1024 <= MAX_SAMPLES_PER_LAUNCH and plan.count > 1


def test_a_budget_without_room_for_one_tile_names_the_key():
    with pytest.raises(KeyedError) as e:
        plan_tiles(640, 480, 64, 0.5)
    assert e.value.key == "render.memory_gb" and "640 x 480" in e.value.message


def test_seeds_of_tiles_differ_and_the_first_is_the_frames():
    seeds = {tile_seed(12345, k, t) for k in range(3) for t in range(50)}
    assert len(seeds) == 150 and tile_seed(12345, 0, 0) == 12345


def renders(memory_gb, seed_set, shift_px=0.0):
    """The engine and K renders, seeded independently of the other side's (``seed_set`` 0 or 1)."""
    loaded = load_config(ROOT / "configs" / "cornell_box.toml",
                         {"camera.width": W, "camera.height": H, "render.spp": SPP, "render.memory_gb": memory_gb})
    e = engine(loaded)
    if shift_px:  # negative control: every tile rendered one pixel off its place
        set_tile = e.sensor.set_tile
        e.sensor.set_tile = lambda x0, y0: set_tile(x0 + shift_px, y0)
    seeds = FrameSeeds(11).mitsuba(2 * K)
    return e, [e.radiance([SPP], [s]).astype(np.float64) for s in seeds[seed_set * K:(seed_set + 1) * K]]


@pytest.fixture(scope="module")
def one_tile():
    e, images = renders(4.0, 0)
    assert e.spec.tiles.count == 1
    return images


def tiled_budget():
    """A budget for bands of 5 rows: 10 tiles, the last one padded by 2 rows."""
    return peak_bytes(W, H, W * 5) / 1e9


def test_tiled_image_agrees_with_one_tile(one_tile):
    e, tiled = renders(tiled_budget(), 1)
    assert (e.spec.tiles.height, e.spec.tiles.count) == (5, 10)
    z = block_z(tiled, one_tile, BLOCK)
    print(f"tiled vs one tile: mean z^2 {np.mean(z**2):.3f}, max |z| {z.max():.2f} over {z.size} block-channels")
    assert np.mean(z**2) <= MAX_MEAN_Z2 and z.max() <= MAX_ABS_Z


def test_a_misplaced_tile_is_detected(one_tile):
    _, shifted = renders(tiled_budget(), 1, shift_px=1.0)
    z = block_z(shifted, one_tile, BLOCK)
    print(f"tiles one pixel off: mean z^2 {np.mean(z**2):.3f}, max |z| {z.max():.2f}")
    assert not (np.mean(z**2) <= MAX_MEAN_Z2 and z.max() <= MAX_ABS_Z)
