"""A TOML principled material with image textures equals Mitsuba's principled BSDF set up by hand.

The scene route (``type = "principled"`` -> :mod:`render.scene.textures` ->
:func:`render.engine.materials.principled_bsdf`) against a dict written here
from Mitsuba's documentation, with the image files read by Mitsuba's own
``Bitmap`` reader (not OpenCV, which the scene route uses): sRGB base colour
from the file, roughness and metallic as the G and B channels of one image,
opacity as the alpha of the base colour image, a normal map read raw. A
textured sphere (whose uv lay images unmirrored, so the map is used as it
is) under a sun and a sky, same sampler seed: the mapping is exact, so the
two renders are the same bytes.
"""

from __future__ import annotations

import numpy as np
from PIL import Image

from render.engine.scene_builder import build_dict
from render.scene.loader import load_scene
from tests.engine.material_scenes import mi, render

LIGHTS = {"sun": {"type": "directional", "direction": [-0.3, -0.2, -1.0], "irradiance": {"type": "rgb", "value": [3.0] * 3}},
          "sky": {"type": "constant", "radiance": {"type": "rgb", "value": [0.3, 0.35, 0.4]}}}


def _images(folder):
    rng = np.random.default_rng(7)
    rgba = rng.integers(0, 256, (16, 32, 4), dtype=np.uint8)
    rgba[:, :, 3] = np.where(rng.random((16, 32)) < 0.3, 0, 255)  # cut-out holes
    Image.fromarray(rgba, "RGBA").save(folder / "base.png")
    Image.fromarray(rng.integers(0, 256, (8, 8, 3), dtype=np.uint8)).save(folder / "rough_metal.png")
    n = rng.normal([0, 0, 4], 1.0, (8, 8, 3))
    n /= np.linalg.norm(n, axis=2, keepdims=True)
    Image.fromarray(np.round((n + 1) / 2 * 255).astype(np.uint8)).save(folder / "normal.png")


def _channel(file, c: int) -> dict:
    """One channel of an image as a raw single-channel bitmap, through Mitsuba's reader."""
    return {"type": "bitmap", "raw": True, "bitmap": mi.Bitmap(np.ascontiguousarray(np.array(mi.Bitmap(str(file)))[:, :, c:c + 1]))}


def test_toml_principled_equals_the_hand_made_bsdf(tmp_path):
    _images(tmp_path)
    (tmp_path / "scene.toml").write_text("""
[[objects]]
shape = "sphere"
radius = 0.9
[objects.material]
type = "principled"
base_color = { type = "image", file = "base.png" }
roughness = { type = "image", file = "rough_metal.png", channel = "G" }
metallic = { type = "image", file = "rough_metal.png", channel = "B" }
opacity = { type = "image", file = "base.png", channel = "A" }
specular = 0.6
clearcoat = 0.3
sheen = 0.2
anisotropic = 0.1
normal_map = { file = "normal.png" }
""")
    shape = build_dict(load_scene(tmp_path / "scene.toml"))["obj1"]
    principled = {"type": "principled", "base_color": {"type": "bitmap", "filename": str(tmp_path / "base.png")},
                  "roughness": _channel(tmp_path / "rough_metal.png", 1), "metallic": _channel(tmp_path / "rough_metal.png", 2),
                  "specular": 0.6, "clearcoat": 0.3, "sheen": 0.2, "anisotropic": 0.1}
    by_hand = {"type": "mask", "opacity": _channel(tmp_path / "base.png", 3),
               "bsdf": {"type": "normalmap", "normalmap": {"type": "bitmap", "filename": str(tmp_path / "normal.png"), "raw": True},
                        "bsdf": principled}}
    hand_shape = {"type": "sphere", "to_world": shape["to_world"], "bsdf": by_hand}
    ours = render(shape, size=24, spp=8, lights=LIGHTS, integrator="path", seed=3)
    theirs = render(hand_shape, size=24, spp=8, lights=LIGHTS, integrator="path", seed=3)
    assert ours.std() > 0.05  # a textured sphere in view, not an empty frame
    np.testing.assert_array_equal(ours, theirs)  # the same BSDF on the same texels: bit for bit
