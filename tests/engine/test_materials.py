"""render.engine.materials: a PrincipledMaterial reaches Mitsuba with its texels, orientation and wrappers.

Tiny head-on renders of a textured quad (tests/engine/material_scenes.py).
An emitter seen directly through a box-filtered pixel that covers exactly
one nearest-filtered texel returns that texel's radiance with no Monte Carlo
noise, so the texture tests compare at float32 rounding: ``FLOAT_TOL``.
sRGB decoding is checked against colour-science's IEC 61966-2-1 decoding.
"""

from __future__ import annotations

import colour
import numpy as np
import pytest

from render.engine.materials import emitter_of, principled_bsdf, scalar_value, wrap_mode
from render.scene.asset_data import PrincipledMaterial, Texture
from tests.engine.material_scenes import quad, render

#: float32 storage and evaluation of a texel (relative, plus an absolute floor for values near 0)
FLOAT_TOL = dict(rtol=1e-5, atol=1e-6)
N = 8


def _emissive(tex: Texture):
    m = PrincipledMaterial(base_color=0.0, specular=0.0, emission=tex)
    return render(quad(principled_bsdf(m), emitter_of(m)), size=N)


def _random_bytes(seed: int = 1) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, 256, (N, N, 3), dtype=np.uint8)


def test_top_row_of_the_image_is_seen_at_the_top_of_the_quad():
    """glTF uv (v = 0 at the top row) given unchanged to Mitsuba: no flip is needed."""
    img = np.zeros((N, N, 3), np.uint8)
    img[0, :, 0] = 255  # marked top row
    img[:, 0, 1] = 255  # marked left column
    out = _emissive(Texture(img, encoding="linear", filter="nearest", source="marks"))
    assert np.array_equal(out[:, :, 0] > 0.5, np.arange(N)[:, None].repeat(N, 1) == 0)
    assert np.array_equal(out[:, :, 1] > 0.5, np.arange(N)[None, :].repeat(N, 0) == 0)


def test_srgb_bytes_are_decoded_once():
    img = _random_bytes()
    out = _emissive(Texture(img, encoding="srgb", filter="nearest", source="srgb"))
    np.testing.assert_allclose(out, colour.cctf_decoding(img / 255.0, function="sRGB"), **FLOAT_TOL)


def test_linear_bytes_and_floats_are_taken_as_they_are():
    img = _random_bytes(2)
    np.testing.assert_allclose(_emissive(Texture(img, encoding="linear", filter="nearest")), img / 255.0, **FLOAT_TOL)
    f = np.random.default_rng(3).uniform(0, 4, (N, N, 3)).astype(np.float32)
    np.testing.assert_allclose(_emissive(Texture(f, filter="nearest")), f, **FLOAT_TOL)


def test_uv_transform_is_applied_in_gltf_coordinates():
    """KHR_texture_transform offset (0.5, 0.25), scale (0.5, 0.5): texel lookup done here by hand."""
    img = _random_bytes(4)
    t = np.array([[0.5, 0.0, 0.5], [0.0, 0.5, 0.25], [0.0, 0.0, 1.0]])
    out = _emissive(Texture(img, encoding="linear", filter="nearest", uv_transform=t))
    centres = (np.arange(N) + 0.5) / N  # pixel centres in glTF uv (u along columns, v down rows)
    u, v = np.meshgrid(centres, centres)
    uu, vv = t[0, 0] * u + t[0, 2], t[1, 1] * v + t[1, 2]
    expected = img[np.floor(vv * N).astype(int) % N, np.floor(uu * N).astype(int) % N] / 255.0
    np.testing.assert_allclose(out, expected, **FLOAT_TOL)


def test_wrap_mode_when_the_axes_differ():
    tex = lambda u, v: Texture(np.zeros((2, 2, 1), np.float32), wrap_u=u, wrap_v=v)  # noqa: E731
    assert wrap_mode(tex("clamp", "clamp")) == "clamp"
    assert wrap_mode(tex("clamp", "repeat")) == "repeat"
    assert wrap_mode(tex("mirror", "clamp")) == "mirror"
    assert wrap_mode(tex("mirror", "repeat")) == "repeat"


def test_a_scalar_texture_renders_as_its_constant():
    """A uniform single-channel roughness/metallic texture gives the same radiance as the numbers (same seed)."""
    lights = {"sun": {"type": "directional", "direction": [0.3, -0.2, -1.0]}}
    const = PrincipledMaterial(base_color=(0.6, 0.3, 0.2), roughness=0.3, metallic=0.25)
    flat = lambda x: Texture(np.full((4, 4, 1), x, np.float32))  # noqa: E731
    textured = PrincipledMaterial(base_color=(0.6, 0.3, 0.2), roughness=flat(0.3), metallic=flat(0.25))
    a = render(quad(principled_bsdf(const)), spp=16, lights=lights, integrator="path")
    b = render(quad(principled_bsdf(textured)), spp=16, lights=lights, integrator="path")
    assert a.mean() > 0.01
    np.testing.assert_allclose(b, a, **FLOAT_TOL)


def test_opacity_texture_masks_the_surface():
    """Opacity 0 in the left half: the constant background (radiance 1) shows through there, exactly."""
    alpha = np.ones((N, N, 1), np.float32)
    alpha[:, : N // 2] = 0.0
    m = PrincipledMaterial(base_color=0.0, specular=0.0, opacity=Texture(alpha, filter="nearest"))
    d = principled_bsdf(m)
    assert d["type"] == "mask"
    out = render(quad(d), size=N, lights={"env": {"type": "constant"}}, integrator="path")
    np.testing.assert_allclose(out[:, : N // 2], 1.0, **FLOAT_TOL)
    # black base colour and zero specular reflect nothing: the opaque half is black
    np.testing.assert_allclose(out[:, N // 2:], 0.0, **FLOAT_TOL)


def test_wrappers_and_parameters():
    m = PrincipledMaterial(eta=1.33, specular=0.9, double_sided=True, opacity=0.5)
    d = principled_bsdf(m)
    assert d["type"] == "mask" and d["opacity"] == 0.5 and d["bsdf"]["type"] == "twosided"
    inner = d["bsdf"]["bsdf"]
    assert inner["eta"] == 1.33 and "specular" not in inner
    # a transmissive principled answers from both sides itself; Mitsuba's twosided refuses it
    glass = principled_bsdf(PrincipledMaterial(spec_trans=1.0, double_sided=True))
    assert glass["type"] == "principled" and glass["specular"] == 0.5
    assert emitter_of(PrincipledMaterial(emission=(0.0, 0.0, 0.0))) is None
    assert emitter_of(PrincipledMaterial()) is None
    assert emitter_of(PrincipledMaterial(emission=(1.0, 2.0, 3.0)))["radiance"]["value"] == [1.0, 2.0, 3.0]


@pytest.mark.parametrize("mat, message", [
    (PrincipledMaterial(roughness=Texture(np.zeros((2, 2, 3), np.float32), source="rgb.png")), "1-channel"),
    (PrincipledMaterial(base_color=Texture(np.zeros((2, 2, 1), np.float32), source="grey.png")), "3-channel"),
    (PrincipledMaterial(specular=Texture(np.zeros((2, 2, 1), np.float32), source="s.png")), "specular"),
    (PrincipledMaterial(normal_map=Texture(np.zeros((2, 2, 3), np.uint8), encoding="srgb", source="n.png")), "linear"),
])
def test_wrong_textures_are_refused(mat, message):
    with pytest.raises(ValueError, match=message):
        principled_bsdf(mat)


def test_srgb_single_channel_is_decoded_by_mitsuba():
    tex = Texture(np.zeros((2, 2, 1), np.uint8), encoding="srgb")
    assert scalar_value(tex)["raw"] is False
    assert scalar_value(Texture(np.zeros((2, 2, 1), np.uint8)))["raw"] is True


@pytest.mark.parametrize("material", [
    '{ type = "diffuse", color = [0.5, 0.5, 0.5], two_sided = true, normal_map = { file = "n.png" }, bump_map = { file = "h.png", scale = 0.01 } }',
    '{ type = "plastic", color = [0.5, 0.5, 0.5], normal_map = { file = "n.png", scale = 0.5 } }',
    '{ type = "principled", base_color = [0.5, 0.5, 0.5], opacity = 0.5, two_sided = true, normal_map = { file = "n.png" } }',
    '{ type = "principled", base_color = [0.5, 0.5, 0.5], spec_trans = 1, two_sided = true, bump_map = { file = "h.png", scale = 0.01 } }',
])
def test_recolouring_finds_the_colour_inside_the_wrappers(tmp_path, material):
    """:func:`render.engine.scene_builder.colour_parameter` names the traversed colour of every wrapper nesting."""
    from PIL import Image

    from render.engine.scene_builder import build_dict, colour_parameter
    from render.scene.loader import load_scene
    from tests.engine.material_scenes import mi

    Image.fromarray(np.full((4, 4, 3), (128, 128, 255), np.uint8)).save(tmp_path / "n.png")
    Image.fromarray(np.arange(16, dtype=np.uint8).reshape(4, 4) * 10, "L").save(tmp_path / "h.png")
    (tmp_path / "s.toml").write_text(f'[[objects]]\nshape = "sphere"\nradius = 1.0\nmaterial = {material}\n')
    scene = load_scene(tmp_path / "s.toml")
    params = mi.traverse(mi.load_dict(build_dict(scene)))
    key = f"obj1.bsdf.{colour_parameter(scene.material_of(scene.objects[0]))}"
    assert key in params.keys()
    np.testing.assert_allclose(np.array(params[key]).ravel(), 0.5)


@pytest.fixture
def spectral():
    from render.engine.setup import start

    yield start("llvm_ad_spectral")
    start("llvm_ad_rgb")  # the rest of the process renders RGB


def test_the_spectral_variant_takes_every_kind_of_bitmap(spectral):
    """Mitsuba's spectral variants refuse raw RGB colour bitmaps (ours keep colours non-raw, data raw), and a
    textured emitter must emit as Mitsuba's own constant emitter colour does (RGB times D65).

    The reference is Mitsuba's handling of a constant ``rgb`` radiance: a
    grey emission texture of the same value must give the same image, same
    seed (a bare bitmap would emit an equal-energy spectrum: about 20 %
    redder in sRGB).
    """
    rng = np.random.default_rng(5)
    kw = dict(base_color=Texture(rng.integers(0, 256, (4, 4, 3), dtype=np.uint8), encoding="srgb"),
              roughness=Texture(rng.random((4, 4, 1)).astype(np.float32)),
              normal_map=Texture(np.full((4, 4, 3), (128, 128, 255), np.uint8)),
              bump_map=Texture(rng.random((4, 4, 1)).astype(np.float32)), opacity=0.9, double_sided=True)
    textured = PrincipledMaterial(emission=Texture(np.full((4, 4, 3), 0.5, np.float32)), **kw)
    constant = PrincipledMaterial(emission=(0.5, 0.5, 0.5), **kw)
    out = render(quad(principled_bsdf(textured), emitter_of(textured)), size=4, spp=16)
    ref = render(quad(principled_bsdf(constant), emitter_of(constant)), size=4, spp=16)
    assert np.isfinite(out).all() and out.mean() > 0.4
    np.testing.assert_allclose(out, ref, **FLOAT_TOL)
