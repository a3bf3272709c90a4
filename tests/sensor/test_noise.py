"""Fixed-pattern noise follows fpn_seed, temporal noise follows the frame seed, files are reproducible."""

from __future__ import annotations

import json

import numpy as np
import pytest

from render.camera.model import CameraModel
from render.cli import main
from render.seeds import FrameSeeds
from render.sensor.config import SensorCfg, VignettingCfg
from render.sensor.model import simulate
from tests.helpers import ROOT

W, H = 96, 64


def cam():
    K = np.array([[80.0, 0.0, 47.5], [0.0, 80.0, 31.5], [0.0, 0.0, 1.0]])
    return CameraModel("pinhole", W, H, K, np.zeros(8), np.eye(3), np.zeros(3))


def shoot(s, L, frame_index):
    radiance = np.full((H, W, 3), L, np.float32)
    return simulate(radiance, cam(), s, FrameSeeds(0, frame_index).noise_rng()).raw.astype(float)


def test_dsnu_pattern_is_the_same_in_every_frame():
    # a dark frame without read noise or dark current is the DSNU pattern alone
    s = SensorCfg(cfa="none", read_noise_e=0.0, dark_current_e_per_s=0.0, dsnu_e=4.0, system_gain_dn_per_e=1.0,
                  bit_depth=16, black_level_dn=1000, fpn_seed=3)
    frames = [shoot(s, 0.0, k) for k in range(3)]
    assert all(np.array_equal(frames[0], f) for f in frames[1:])
    other = shoot(s.model_copy(update={"fpn_seed": 4}), 0.0, 0)
    assert not np.array_equal(frames[0], other)
    # its amplitude: sigma of 6144 samples is known to 0.9 % (1 sigma); rounding adds 1/12 DN^2
    assert np.std(frames[0]) == pytest.approx(np.sqrt(4.0 ** 2 + 1 / 12), rel=0.04)


def test_prnu_pattern_is_shared_and_temporal_noise_is_not():
    s = SensorCfg(cfa="none", read_noise_e=0.0, dark_current_e_per_s=0.0, dsnu_e=0.0, prnu=0.05, system_gain_dn_per_e=1.0,
                  bit_depth=16, full_well_e=1e6, exposure_s=0.002, fpn_seed=3, vignetting=VignettingCfg(natural=False))
    a, b = shoot(s, 1.0, 0), shoot(s, 1.0, 1)
    c = shoot(s.model_copy(update={"fpn_seed": 9}), 1.0, 0)
    assert not np.array_equal(a, b)  # different frame seeds: different shot noise
    assert np.array_equal(a, shoot(s, 1.0, 0))  # same frame seed: the same frame
    mu = a.mean()
    var_fpn, var_shot = (0.05 * mu) ** 2, mu  # PRNU variance and Poisson variance (electrons, K = 1)
    rho = var_fpn / (var_fpn + var_shot + 1 / 12)
    corr = np.corrcoef(a.ravel(), b.ravel())[0, 1]
    other = np.corrcoef(a.ravel(), c.ravel())[0, 1]
    print(f"frame-to-frame correlation {corr:.4f} (expected PRNU share {rho:.4f}, limit 0.02); "
          f"with another fpn_seed {other:+.4f} (limit 0.05)")
    # the correlation of two frames is the pattern's share of the variance;
    # the sample correlation of 6144 pixels scatters by about (1 - rho^2) / sqrt(N) = 0.003
    assert corr == pytest.approx(rho, abs=0.02)
    assert abs(other) < 0.05  # another camera: an unrelated pattern (4 sigma)


def test_temporal_noise_variance_is_shot_plus_read_plus_quantisation():
    K, read = 0.5, 3.0
    s = SensorCfg(cfa="none", read_noise_e=read, dark_current_e_per_s=100.0, dsnu_e=2.0, prnu=0.02, system_gain_dn_per_e=K,
                  bit_depth=16, full_well_e=1e6, exposure_s=0.001, vignetting=VignettingCfg(natural=False))
    a, b = shoot(s, 1.0, 0), shoot(s, 1.0, 1)
    var = np.var(a - b) / 2  # the difference of two frames cancels the fixed pattern
    mean_e = (0.5 * (a + b).mean() - s.black_level_dn) / K
    expected = K * K * (mean_e + read ** 2) + 1 / 12  # EMVA 1288 linear model
    print(f"temporal variance {var:.3f} DN^2, EMVA 1288 model {expected:.3f} DN^2 ({var / expected - 1:+.2%}, limit 6 %)")
    assert var == pytest.approx(expected, rel=0.06)  # a variance of 6144 samples: 1.8 % (1 sigma)


FLAT = f"""
seed = 5
[scene]
file = "{ROOT / 'scenes' / 'flat_field.toml'}"
[camera]
model = "pinhole"
width = 48
height = 32
fov_deg = 60.0
position = [0.0, 0.0, 0.0]
look_at = [0.0, 0.0, 1.0]
[render]
spp = 2
threads = 1
[sensor]
exposure_s = 0.004
prnu = 0.03
[outputs]
dng = true
"""


def test_same_config_and_seed_give_identical_files(tmp_path):
    cfg = tmp_path / "det.toml"
    cfg.write_text(FLAT)
    outs = [tmp_path / name for name in ("a", "b", "c")]
    assert main(["image", str(cfg), "--out", str(outs[0]), "--quiet"]) == 0
    assert main(["image", str(cfg), "--out", str(outs[1]), "--quiet"]) == 0
    assert main(["image", str(cfg), "--out", str(outs[2]), "--quiet", "--seed", "6"]) == 0
    names = sorted(p.name for p in outs[0].iterdir())
    assert names == ["det.dng", "det.exr", "det.json", "det.png", "det_raw.tiff"]
    for name in names:
        assert (outs[0] / name).read_bytes() == (outs[1] / name).read_bytes(), name
    import tifffile

    raws = [tifffile.imread(o / "det_raw.tiff").astype(float) for o in (outs[0], outs[2])]
    assert not np.array_equal(*raws)  # another seed: other temporal noise
    meta = json.loads((outs[0] / "det.json").read_text())
    assert meta["sensor"]["parameters"]["fpn_seed"] == 0
