"""Raw outputs: the uint16 TIFF mosaic and the DNG, checked with LibRaw (rawpy)."""

from __future__ import annotations

import json

import numpy as np
import pytest
import rawpy
import tifffile

from render.camera.model import CameraModel
from render.cli import main
from render.io.dng import write_dng
from render.io.images import write_tiff
from render.isp.config import IspCfg
from render.isp.pipeline import develop
from render.seeds import FrameSeeds
from render.sensor.channels import rgb_channels
from render.sensor.config import SensorCfg
from render.sensor.model import simulate
from tests.helpers import ROOT


def pattern_from_rawpy(raw) -> str:
    desc = raw.color_desc.decode()
    return "".join(desc[i] for i in raw.raw_pattern.ravel())


@pytest.mark.parametrize("pattern", ["RGGB", "BGGR", "GRBG", "GBRG"])
def test_rawpy_reads_the_dng(tmp_path, pattern):
    H, W = 40, 54
    K = np.array([[50.0, 0.0, 26.5], [0.0, 50.0, 19.5], [0.0, 0.0, 1.0]])
    cam = CameraModel("pinhole", W, H, K, np.zeros(8), np.eye(3), np.zeros(3))
    s = SensorCfg(cfa=pattern, exposure_s=0.003, bit_depth=14, black_level_dn=512, system_gain_dn_per_e=1.2)
    radiance = np.random.default_rng(1).uniform(0.2, 1.5, (H, W, 3)).astype(np.float32) * np.array([1.0, 0.7, 0.4], np.float32)
    frame = simulate(radiance, cam, s, FrameSeeds(0).noise_rng())
    _, info = develop(frame, IspCfg(), rgb_channels())
    write_tiff(tmp_path / "raw.tiff", frame.raw)
    write_dng(tmp_path / "raw.dng", frame.raw, pattern, frame.black_level_dn, frame.white_level_dn,
              info["xyz_to_camera"], info["as_shot_neutral"])
    mosaic = tifffile.imread(tmp_path / "raw.tiff")
    assert mosaic.dtype == np.uint16
    with rawpy.imread(str(tmp_path / "raw.dng")) as r:
        assert np.array_equal(r.raw_image_visible, mosaic)
        assert pattern_from_rawpy(r) == pattern  # colour letters of the 2x2 block, row by row
        assert list(r.black_level_per_channel) == [s.black_level_dn] * 4
        assert r.white_level == frame.white_level_dn == round(s.black_level_dn + s.system_gain_dn_per_e * s.full_well_e)
        # LibRaw's camera white balance is 1 / AsShotNeutral (green = 1); rationals of denominator 1e6
        wb = np.array(r.camera_whitebalance[:3])
        np.testing.assert_allclose(wb / wb[1], np.array(info["white_balance_gains"]) / info["white_balance_gains"][1], rtol=1e-5)
        # LibRaw derives camera -> sRGB from ColorMatrix1: the RGB variant's camera is sRGB
        # after white balance, so LibRaw must find the identity (its own sRGB constants have 4 digits)
        np.testing.assert_allclose(r.color_matrix[:, :3], np.eye(3), atol=2e-3)


def test_rendered_frame_raw_and_dng_agree(tmp_path):
    cfg = tmp_path / "ff.toml"
    cfg.write_text(f"""
[scene]
file = "{ROOT / 'scenes' / 'flat_field.toml'}"
[camera]
width = 48
height = 32
fov_deg = 50.0
position = [0.0, 0.0, 0.0]
look_at = [0.0, 0.0, 1.0]
[render]
spp = 1
[sensor]
cfa = "GBRG"
exposure_s = 0.003
[outputs]
exr = false
dng = true
""")
    assert main(["image", str(cfg), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    meta = json.loads((tmp_path / "out" / "ff.json").read_text())
    mosaic = tifffile.imread(tmp_path / "out" / "ff_raw.tiff")
    with rawpy.imread(str(tmp_path / "out" / "ff.dng")) as r:
        assert np.array_equal(r.raw_image_visible, mosaic)
        assert pattern_from_rawpy(r) == meta["sensor"]["cfa"] == "GBRG"
        assert list(r.black_level_per_channel) == [meta["sensor"]["black_level_dn"]] * 4
        assert r.white_level == meta["sensor"]["white_level_dn"]
    assert meta["files"]["raw"] == "ff_raw.tiff" and meta["files"]["dng"] == "ff.dng"
