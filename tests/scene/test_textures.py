"""render.scene.textures: image files decoded once, in the channels and transfer function of their role.

References: Pillow's decoding of the same PNG files (the module reads them
with OpenCV), colour-science's IEC 61966-2-1 sRGB decoding for 16-bit sRGB
data, the OpenEXR package's own writer for float data.
"""

from __future__ import annotations

import colour
import cv2
import numpy as np
import pytest
from PIL import Image

from render.io.exr import write_exr
from render.scene.description import Material
from render.scene.textures import TextureError, principled_material, read_texture, texture_problem


@pytest.fixture
def rgba(tmp_path):
    data = np.random.default_rng(0).integers(0, 256, (5, 7, 4), dtype=np.uint8)
    Image.fromarray(data, "RGBA").save(tmp_path / "rgba.png")
    return tmp_path / "rgba.png", data


def test_colour_is_rgb_bytes_as_pillow_reads_them(rgba):
    path, data = rgba
    tex = read_texture(path, "colour")
    assert tex.data.dtype == np.uint8 and tex.encoding == "srgb" and tex.channels == 3
    np.testing.assert_array_equal(tex.data, np.asarray(Image.open(path).convert("RGB")))
    assert read_texture(path, "colour") is tex  # decoded once


@pytest.mark.parametrize("channel, index", [("R", 0), ("G", 1), ("B", 2), ("A", 3)])
def test_a_channel_of_a_colour_image(rgba, channel, index):
    path, data = rgba
    tex = read_texture(path, "scalar", channel=channel)
    assert tex.encoding == "linear" and tex.channels == 1
    np.testing.assert_array_equal(tex.data[:, :, 0], data[:, :, index])


def test_grey_images(tmp_path):
    grey = np.arange(12, dtype=np.uint8).reshape(3, 4) * 20
    Image.fromarray(grey, "L").save(tmp_path / "grey.png")
    np.testing.assert_array_equal(read_texture(tmp_path / "grey.png", "scalar").data[:, :, 0], grey)
    np.testing.assert_array_equal(read_texture(tmp_path / "grey.png", "scalar", channel="G").data[:, :, 0], grey)
    np.testing.assert_array_equal(read_texture(tmp_path / "grey.png", "colour").data, np.repeat(grey[:, :, None], 3, 2))
    assert "three channels" in texture_problem(tmp_path / "grey.png", "normal")
    assert "alpha" in texture_problem(tmp_path / "grey.png", "scalar", channel="A")


def test_sixteen_bit_data_become_float(tmp_path):
    rgb16 = np.random.default_rng(1).integers(0, 65536, (3, 4, 3), dtype=np.uint16)
    cv2.imwrite(str(tmp_path / "16.png"), rgb16[:, :, ::-1])  # OpenCV writes BGR
    linear = read_texture(tmp_path / "16.png", "colour", encoding="linear")
    assert linear.data.dtype == np.float32 and linear.encoding == "linear"
    np.testing.assert_allclose(linear.data, rgb16 / 65535.0, rtol=1e-6)
    srgb = read_texture(tmp_path / "16.png", "colour")
    np.testing.assert_allclose(srgb.data, colour.cctf_decoding(rgb16 / 65535.0, function="sRGB"), rtol=1e-6, atol=1e-9)


def test_exr_is_linear_float(tmp_path):
    planes = {c: np.full((2, 3), v, np.float32) for c, v in zip("RGB", (0.25, 0.5, 4.0))}
    write_exr(tmp_path / "e.exr", planes)
    tex = read_texture(tmp_path / "e.exr", "colour")
    assert tex.encoding == "linear"
    np.testing.assert_array_equal(tex.data, np.stack([planes[c] for c in "RGB"], axis=2))
    assert "[0, 1]" in texture_problem(tmp_path / "e.exr", "scalar", channel="B")


def test_problems(tmp_path, rgba):
    (tmp_path / "bad.png").write_bytes(b"\x89PNG\r\n\x1a\nnot really")
    assert "decode" in texture_problem(tmp_path / "bad.png", "colour")
    assert "channel" in texture_problem(rgba[0], "scalar")
    assert "three channels" in texture_problem(rgba[0], "normal", channel="R")
    with pytest.raises(TextureError, match="linear"):
        read_texture(rgba[0], "normal", encoding="srgb")


def test_principled_material_from_the_scene_format(rgba):
    path, data = rgba
    m = Material.model_validate({"type": "principled", "base_color": [0.1, 0.2, 0.3], "ior": 1.4, "two_sided": True,
                                 "roughness": {"type": "image", "file": str(path), "channel": "G"}})
    p = principled_material(m)
    assert p.base_color == (0.1, 0.2, 0.3) and p.eta == 1.4 and p.double_sided and p.metallic == 0.0
    np.testing.assert_array_equal(p.roughness.data[:, :, 0], data[:, :, 1])
    assert principled_material(Material(type="principled")).eta is None
