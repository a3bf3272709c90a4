"""The spectral variant (``llvm_ad_spectral``) renders every shipped scene as the RGB variant does.

Each scene in ``scenes/`` is rendered tiny (48 px wide, 32 spp) through the
camera of a config in ``configs/`` that uses it (K scaled to the small
image: ``f' = f s``, ``c' = (c + 0.5) s - 0.5``, so the view is the same),
with the same model, pose, lens and distortion, once in each variant. The
RGB render is the independent reference: the image means agree in
luminance Y within 3 % and in chromaticity xy within 0.01 (the bounds and
their reason are those of the Cornell box below, the scene with the most
bounces between coloured surfaces; measured over the four scenes at 16 and
64 spp: |Y| <= 0.8 %, |xy| <= 0.0045). Issue 2 asks for one config per
shipped scene, so a scene without one fails here.

"Non-negative" is checked in CIE XYZ: Mitsuba's spectral film accumulates
each sample's XYZ (the CIE 1931 matching functions are non-negative) and
stores it as linear sRGB, so a pixel's sRGB components may legitimately be
slightly negative (out-of-gamut colours such as the Cornell box's red wall
under its orange light, or Monte Carlo noise in a channel near zero), but
its XYZ, recovered with colour-science's sRGB matrix, may not. Tolerance
1e-3 of the image's largest Y: Mitsuba's XYZ -> sRGB matrix is rounded to
four decimals, colour-science's is exact.

RGB against spectral on the Cornell box: the spectral variant upsamples
every RGB reflectance and the emitter's RGB radiance to spectra (Jakob and
Hanika 2019), and a product of upsampled spectra integrated against the
matching functions is not the product of the RGB triplets; over the
multiple bounces of the box this moves the mean colour by a few per cent
(here blue by -10 %, where blue is 8 % of the light's radiance). Compared
are luminance Y (within 3 %) and chromaticity xy (within 0.01, about twice
a just-noticeable difference); measured: Y -1.3 %, xy (+0.003, +0.003),
Delta E 2000 0.64. Monte Carlo noise of the means at 64 spp: ~0.2 %.
"""

from __future__ import annotations

from pathlib import Path

import colour
import numpy as np
import pytest

from render.api import load_config
from render.config import validate_frame
from render.errors import ConfigError
from render.seeds import FrameSeeds
from render.validation import read_toml
from tests.helpers import ROOT, engine

TINY_WIDTH = 48
SPP = 16
XYZ_NEG_TOL = 1e-3
SRGB = colour.RGB_COLOURSPACES["sRGB"]
SCENES = sorted(p for p in (ROOT / "scenes").iterdir() if p.suffix in (".toml", ".xml"))


def config_cameras() -> dict:
    """Scene file (resolved) -> CameraModel of the first frame config (sorted by name) that renders it.

    Dataset configs (a ``[dataset]`` table) come last, for a scene no other
    config renders, and only when their ``[camera]`` is a frame of its own:
    their camera may be drawn per frame.
    """
    cams = {}
    paths = sorted((ROOT / "configs").glob("*.toml"))
    for path in [p for p in paths if "dataset" not in read_toml(p)] + [p for p in paths if "dataset" in read_toml(p)]:
        try:
            loaded = load_config(path)
        except ConfigError:
            if "dataset" in read_toml(path):  # a pose left to the dataset's orbit or views
                continue
            raise
        cams.setdefault(Path(loaded.cfg.scene.file).resolve(), loaded.camera)
    return cams


def tiny_camera(cam) -> dict:
    """Camera keys for the same view as ``cam`` at TINY_WIDTH pixels across."""
    s = TINY_WIDTH / cam.width
    K = cam.K
    out = {"model": cam.model, "width": TINY_WIDTH, "height": max(1, round(cam.height * s)),
           "cx": (K[0, 2] + 0.5) * s - 0.5, "cy": (K[1, 2] + 0.5) * s - 0.5,
           "R": np.asarray(cam.R).tolist(), "t": np.asarray(cam.t).tolist()}
    if cam.model == "orthographic":
        out["metres_per_pixel"] = cam.metres_per_pixel / s
        return out
    out.update(fx=K[0, 0] * s, fy=K[1, 1] * s, skew=K[0, 1] * s)
    if cam.has_distortion:
        out["distortion"] = dict(zip(["k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6"], map(float, cam.dist)))
    if cam.model == "thin_lens":
        out["lens"] = {"focal_length_mm": cam.focal_length_m * 1e3, "f_number": cam.f_number,
                       "focus_distance_m": cam.focus_distance_m}
    return out


def render(scene_file, camera, variant, spp=SPP):
    raw = {"scene": {"file": str(scene_file)}, "camera": camera, "render": {"spp": spp, "variant": variant}}
    renderer = engine(validate_frame(ROOT / "configs" / "spectral_test.toml", raw))
    counts = renderer.pass_counts(spp)
    return renderer.radiance(counts, FrameSeeds(3).mitsuba(len(counts))).astype(np.float64)


@pytest.fixture(scope="module")
def cameras():
    return config_cameras()


#: spectral against RGB image means (module docstring)
Y_REL_TOL, XY_TOL = 0.03, 0.01
#: a sky of Mitsuba's ``sunsky``: its RGB variants evaluate Hosek and Wilkie's RGB fit of the sky model
#: and its spectral variants the spectral fit (two separately fitted datasets, not one upsampled from the
#: other), and the sun's radiance per wavelength: the two differ in luminance by a few per cent
#: (measured on scenes/sunsky_demo.toml: spectral -3.9 %); the chromaticity bound stays
SUNSKY_Y_REL_TOL = 0.06


@pytest.mark.parametrize("scene", SCENES, ids=lambda p: p.name)
def test_spectral_variant_renders_scene_as_rgb_does(scene, cameras):
    assert scene.resolve() in cameras, f"no config in configs/ renders {scene.name}"
    camera = tiny_camera(cameras[scene.resolve()])
    spectral = render(scene, camera, "llvm_ad_spectral", spp=32)
    rgb = render(scene, camera, "llvm_ad_rgb", spp=32)
    XYZ = colour.RGB_to_XYZ(spectral, SRGB, apply_cctf_decoding=False)
    assert XYZ.min() >= -XYZ_NEG_TOL * XYZ[..., 1].max()
    ref = colour.RGB_to_XYZ(rgb.mean(axis=(0, 1)), SRGB, apply_cctf_decoding=False)
    mean = XYZ.mean(axis=(0, 1))
    dxy = np.abs(colour.XYZ_to_xy(mean) - colour.XYZ_to_xy(ref)).max()
    print(f"{scene.name}: spectral Y {mean[1]:.4f} vs RGB {ref[1]:.4f} ({mean[1] / ref[1] - 1:+.2%}, limit {Y_REL_TOL:.0%}), "
          f"xy off by {dxy:.4f} (limit {XY_TOL})")
    assert ref[1] > 0  # the camera sees the lit scene
    sky = any(light.get("type") == "sunsky" for light in read_toml(scene).get("lights", [])) if scene.suffix == ".toml" else False
    assert mean[1] == pytest.approx(ref[1], rel=SUNSKY_Y_REL_TOL if sky else Y_REL_TOL)
    assert dxy <= XY_TOL


def test_flat_field_stays_white_in_spectral():
    """A constant environment of radiance (1, 1, 1) is D65 white: the spectral film gives back (1, 1, 1).

    Tolerance 1 %: the round trip RGB -> spectrum -> XYZ -> sRGB of white is
    exact but for the rounding of Mitsuba's matrices and the Monte Carlo
    sampling of wavelengths (4 per sample, 16 spp, ~1e-3 per pixel mean).
    """
    cam = {"model": "pinhole", "width": 16, "height": 12, "fov_deg": 60.0, "position": [0.0, 0.0, 0.0], "look_at": [0.0, 0.0, 1.0]}
    img = render(ROOT / "scenes" / "flat_field.toml", cam, "llvm_ad_spectral")
    print(f"flat field in spectral: mean RGB {img.mean(axis=(0, 1))} (expected 1, rel. limit 0.01)")
    np.testing.assert_allclose(img.mean(axis=(0, 1)), 1.0, rtol=0.01)


def test_cornell_box_colour_agrees_between_rgb_and_spectral():
    cam = {"model": "pinhole", "width": TINY_WIDTH, "height": 36, "fov_deg": 40.0,
           "position": [0.0, 1.0, 3.4], "look_at": [0.0, 1.0, 0.0]}
    scene = ROOT / "scenes" / "cornell_box.toml"
    means = [render(scene, cam, v, spp=64).mean(axis=(0, 1)) for v in ("llvm_ad_rgb", "llvm_ad_spectral")]
    rgb, spectral = (colour.RGB_to_XYZ(m, SRGB, apply_cctf_decoding=False) for m in means)
    print(f"Cornell box: spectral Y {spectral[1] / rgb[1] - 1:+.2%} from RGB (limit 3 %), xy off by "
          f"{colour.XYZ_to_xy(spectral) - colour.XYZ_to_xy(rgb)} (limit 0.01)")
    assert spectral[1] == pytest.approx(rgb[1], rel=0.03)
    np.testing.assert_allclose(colour.XYZ_to_xy(spectral), colour.XYZ_to_xy(rgb), atol=0.01)


PATCH_RGB8 = [200, 128, 60]


@pytest.mark.parametrize("variant", ["llvm_ad_rgb", "llvm_ad_spectral"])
@pytest.mark.parametrize("encoding", ["linear", "srgb"])
def test_image_texture_reflectance(tmp_path, encoding, variant):
    """An 8-bit image texture on a diffuse rectangle under a uniform environment of radiance 1.

    A Lambertian surface under uniform unit radiance reflects L = rho, so the
    image is the texture's reflectance: the 8-bit value / 255 for "linear",
    colour-science's sRGB decoding of it for "srgb". Tolerance 1 %: Monte
    Carlo noise of the 256-pixel mean at 64 spp ~0.03 %, and the spectral
    round trip of this in-gamut colour under white light is exact to ~1e-3
    (measured: within 0.12 % in every case).
    """
    from PIL import Image

    Image.fromarray(np.full((8, 8, 3), PATCH_RGB8, np.uint8)).save(tmp_path / "patch.png")
    scene = tmp_path / "patch.toml"
    scene.write_text(f"""
[[objects]]
shape = "rectangle"
size = [2.0, 2.0]
material = {{ type = "diffuse", color = {{ type = "image", file = "patch.png", encoding = "{encoding}" }} }}

[[lights]]
type = "constant"
radiance = [1.0, 1.0, 1.0]
""")
    # orthographic, 0.8 m across: every pixel sees the inside of the 2 m rectangle
    cam = {"model": "orthographic", "width": 16, "height": 16, "metres_per_pixel": 0.05,
           "position": [0.0, 0.0, 3.0], "look_at": [0.0, 0.0, 0.0]}
    raw = {"scene": {"file": str(scene)}, "camera": cam, "render": {"spp": 64, "variant": variant, "max_depth": 2}}
    renderer = engine(validate_frame(tmp_path / "patch_cfg.toml", raw))
    img = renderer.radiance([64], FrameSeeds(5).mitsuba(1)).astype(np.float64)
    rho = np.array(PATCH_RGB8) / 255.0
    if encoding == "srgb":
        rho = colour.cctf_decoding(rho, function="sRGB")
    print(f"{encoding} texture, {variant}: mean {img.mean(axis=(0, 1))}, reflectance {rho} "
          f"(largest rel. error {np.max(np.abs(img.mean(axis=(0, 1)) / rho - 1)):.2%}, limit 1 %)")
    np.testing.assert_allclose(img.mean(axis=(0, 1)), rho, rtol=0.01)
