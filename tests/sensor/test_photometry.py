"""Photometry: the camera equation, cos^4, optical vignetting, the f-number and auto exposure.

The end-to-end tests render the flat field (uniform radiance 1 W m^-2 sr^-1
per band, so every Mitsuba sample is exact) and compare the raw DN with the
textbook camera equation computed here with SciPy's constants.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import scipy.constants as const
import tifffile

from render.api import load_config, render_frame, write_frame
from render.camera.model import CameraModel
from render.cli import main
from render.seeds import FrameSeeds
from render.sensor.config import SensorCfg, VignettingCfg
from render.sensor.model import simulate
from tests.helpers import ROOT

BAND_CENTRES_M = np.array([650e-9, 550e-9, 450e-9])  # documented photon wavelengths of R, G, B


def photons_per_s(L, N, pitch_um, T=1.0):
    """pi L T / (4 N^2) A lambda / (h c) for each band, (3,) photons per second."""
    return math.pi * L * T / (4 * N * N) * (pitch_um * 1e-6) ** 2 * BAND_CENTRES_M / (const.h * const.c)


def cos4_from_K(K, W, H):
    """cos^4 of the angle between the optical axis and the ray K^-1 (u, v, 1)."""
    v, u = np.mgrid[0:H, 0:W].astype(float)
    rays = np.linalg.inv(np.asarray(K, float)) @ np.stack([u.ravel(), v.ravel(), np.ones(u.size)])
    cos = rays[2] / np.linalg.norm(rays, axis=0)
    return (cos ** 4).reshape(H, W)


def render(tmp_path, text, *args):
    cfg = tmp_path / "cfg.toml"
    cfg.write_text(text)
    out = tmp_path / "out"
    assert main(["image", str(cfg), "--out", str(out), "--quiet", *args]) == 0
    meta = json.loads((out / "cfg.json").read_text())
    return tifffile.imread(out / "cfg_raw.tiff"), meta


FLAT_FIELD = f"""
[scene]
file = "{ROOT / 'scenes' / 'flat_field.toml'}"
[camera]
model = "pinhole"
width = 64
height = 48
fx = 40.0
fy = 52.0
cx = 21.3
cy = 30.1
skew = 4.0
position = [0.0, 0.0, 0.0]
look_at = [0.0, 0.0, 1.0]
[render]
spp = 1
[outputs]
exr = false
"""


def test_flat_field_relative_illumination_is_cos4(tmp_path):
    K_DN = 0.05
    text = FLAT_FIELD + f"""
[sensor]
noise = false
cfa = "none"
f_number = 2.8
exposure_s = 0.15
full_well_e = 5e6
dark_current_e_per_s = 0.0
system_gain_dn_per_e = {K_DN}
bit_depth = 16
black_level_dn = 100
"""
    raw, meta = render(tmp_path, text)
    K = np.array(meta["camera"]["K"])
    assert K[0, 0] != K[1, 1] and K[0, 1] != 0  # fx != fy, skew, principal point off-centre
    s = meta["sensor"]["parameters"]
    on_axis_e = s["quantum_efficiency"] * photons_per_s(1.0, 2.8, s["pixel_pitch_um"]).sum() * s["exposure_s"]
    measured = (raw.astype(float) - s["black_level_dn"]) / K_DN / on_axis_e
    expected = cos4_from_K(K, 64, 48)
    err = np.abs(measured / expected - 1.0)
    print(f"cos^4: relative illumination from {expected.min():.3f} to {expected.max():.3f}, max deviation {err.max():.2e}")
    assert expected.min() < 0.6  # a wide field: the test sees a real fall-off
    assert err.max() < 0.01  # the 1 %; quantisation alone is 1e-5 here


def test_flat_field_config_mean_dn_follows_camera_equation(tmp_path):
    """configs/flat_field.toml (shrunk to 64x48), with all its noise, against the camera equation."""
    cfg = ROOT / "configs" / "flat_field.toml"
    out = tmp_path / "ff"
    overrides = {"camera.width": 64, "camera.height": 48, "camera.fx": 60.0, "camera.fy": 66.0, "camera.cx": 34.0, "camera.cy": 22.0}
    loaded = load_config(cfg, overrides)
    write_frame(render_frame(loaded), out)
    raw = tifffile.imread(out / "flat_field_raw.tiff").astype(float)
    meta = json.loads((out / "flat_field.json").read_text())
    s = loaded.cfg.sensor
    cos4 = cos4_from_K(loaded.camera.K, 64, 48)
    rate = photons_per_s(1.0, s.f_number, s.pixel_pitch_um)
    t = s.exposure_s
    # photons per pixel per channel in the JSON: the camera equation averaged over the image
    for c, r in zip("RGB", rate):
        assert meta["sensor"]["mean_photons_per_pixel"][c] == pytest.approx(r * t * cos4.mean(), rel=1e-5)  # float32 sums
    e = (raw - s.black_level_dn) / s.system_gain_dn_per_e
    for (dy, dx), c in zip([(0, 0), (0, 1), (1, 0), (1, 1)], s.cfa):
        ch = "RGB".index(c)
        expected = s.quantum_efficiency * rate[ch] * t * cos4[dy::2, dx::2] + s.dark_current_e_per_s * t
        got = e[dy::2, dx::2].mean()
        print(f"flat field {c} at ({dy}, {dx}): {got:.1f} e- (camera equation {expected.mean():.1f}, {100 * (got / expected.mean() - 1):+.3f} %)")
        # shot noise (1/sqrt(5000 e-) per pixel) and PRNU (1 %) over 768 pixels: 0.06 % (1 sigma)
        assert got == pytest.approx(expected.mean(), rel=0.004), c
    assert meta["sensor"]["exposure_s"] == t
    assert (out / "flat_field.dng").exists() and (out / "flat_field.png").exists()


def _cam(model="pinhole", W=40, H=30, fx=30.0, **kw):
    K = np.array([[fx, 0.0, (W - 1) / 2], [0.0, fx, (H - 1) / 2], [0.0, 0.0, 1.0]])
    return CameraModel(model, W, H, K, np.zeros(8), np.eye(3), np.zeros(3), **kw)


def _electrons(cam, s, L=1.0):
    radiance = np.full((cam.height, cam.width, 3), L, np.float32)
    frame = simulate(radiance, cam, s, FrameSeeds(0).noise_rng())
    return (frame.raw.astype(float) - s.black_level_dn) / s.system_gain_dn_per_e, frame


def test_optical_vignetting_polynomial():
    a = [-0.3, 0.05]
    s = SensorCfg(noise=False, cfa="none", bit_depth=16, system_gain_dn_per_e=1.0, full_well_e=1e6, exposure_s=0.005,
                  dark_current_e_per_s=0.0, vignetting=VignettingCfg(natural=False, relative_illumination=a))
    cam = _cam()
    e, _ = _electrons(cam, s)
    v, u = np.mgrid[0:30, 0:40].astype(float)
    r = np.hypot(u - 19.5, v - 14.5) / (0.5 * math.hypot(40, 30))
    ri = 1 + a[0] * r ** 2 + a[1] * r ** 4
    on_axis = s.quantum_efficiency * photons_per_s(1.0, 2.8, s.pixel_pitch_um).sum() * s.exposure_s  # default f-number 2.8
    np.testing.assert_allclose(e / on_axis, ri, rtol=1e-4)  # quantisation: 0.5 e- of >= 20000 e-


def test_thin_lens_uses_the_working_f_number():
    f, N, s_o = 0.05, 2.0, 0.5
    cam = _cam("thin_lens", focal_length_m=f, f_number=N, focus_distance_m=s_o)
    s = SensorCfg(noise=False, cfa="none", bit_depth=16, system_gain_dn_per_e=1.0, full_well_e=1e7, exposure_s=0.004,
                  dark_current_e_per_s=0.0, vignetting=VignettingCfg(natural=False))
    e, frame = _electrons(cam, s)
    s_i = f * s_o / (s_o - f)  # thin-lens equation
    expected = s.quantum_efficiency * photons_per_s(1.0, N * s_i / f, s.pixel_pitch_um).sum() * s.exposure_s
    np.testing.assert_allclose(e, expected, rtol=2e-5)  # quantisation: 0.5 e- of ~37000 e-
    assert e.max() < 65535  # not clipped by the ADC
    assert frame.metadata["f_number"] == pytest.approx(N * s_i / f)


def test_orthographic_camera_has_no_cos4():
    cam = _cam("orthographic", metres_per_pixel=0.01)
    s = SensorCfg(noise=False, cfa="none", bit_depth=16, system_gain_dn_per_e=0.1, full_well_e=1e7)
    e, _ = _electrons(cam, s)
    assert np.ptp(e) == 0


def test_auto_exposure_puts_the_percentile_at_the_fraction_of_full_well():
    s = SensorCfg(noise=False, exposure_s="auto", auto_exposure_percentile=95.0, auto_exposure_fraction=0.7,
                  cfa="RGGB", bit_depth=16, system_gain_dn_per_e=1.0, full_well_e=30000.0, dark_current_e_per_s=20.0)
    cam = _cam(W=64, H=48)
    radiance = np.random.default_rng(2).lognormal(-1.0, 1.0, (48, 64, 3)).astype(np.float32)
    frame = simulate(radiance, cam, s, FrameSeeds(0).noise_rng())
    e = frame.raw.astype(float) - s.black_level_dn
    # percentile of the (noise-free, quantised to 1 e-) electrons: within the
    # 0.5 e- rounding and the spread between neighbouring order statistics
    assert np.percentile(e, 95.0) == pytest.approx(0.7 * s.full_well_e, rel=2e-3)
    assert frame.metadata["exposure_s"] == frame.exposure_s > 0
    assert frame.metadata["auto_exposure"]["percentile"] == 95.0


# ------------------------------------------------------------ the functions of render.sensor.photometry
def test_cos4_is_that_of_the_pixel_rays():
    """cos^4 of every pixel from K^-1 (u, v, 1) (numpy's inverse here), skew and off-centre principal point included."""
    from render.sensor.photometry import cos4

    K = np.array([[40.0, 4.0, 21.3], [0.0, 52.0, 30.1], [0.0, 0.0, 1.0]])
    cam = CameraModel("pinhole", 64, 48, K, np.zeros(8), np.eye(3), np.zeros(3))
    ours, ref = cos4(cam), cos4_from_K(K, 64, 48)
    err = np.max(np.abs(ours / ref - 1))
    print(f"cos^4: from {ref.min():.4f} to {ref.max():.4f}, largest relative difference {err:.1e} (limit 1e-6, float32)")
    assert ours.dtype == np.float32 and err < 1e-6
    assert ref.min() < 0.3  # the corners are far off axis: a wrong K would show


def test_irradiance_per_radiance_is_pi_T_over_4_N_squared():
    """By hand: f/2, T = 1: pi / 16 = 0.19634954; f/2.8, T = 0.9: 0.9 pi / 31.36 = 0.09016050."""
    from render.sensor.photometry import irradiance_per_radiance

    assert irradiance_per_radiance(2.0, 1.0) == pytest.approx(0.19634954, rel=1e-8)
    assert irradiance_per_radiance(2.8, 0.9) == pytest.approx(0.09016050, rel=1e-7)


def test_photometric_f_number_sources():
    """Thin lens: working f-number N s_i / f (f/2, 50 mm at 0.5 m: s_i = 55.556 mm, N_w = 2.2222); pinhole: [sensor] or 2.8."""
    from render.sensor.photometry import DEFAULT_F_NUMBER, photometric_f_number

    lens = _cam("thin_lens", focal_length_m=0.05, f_number=2.0, focus_distance_m=0.5)
    N, source = photometric_f_number(lens, SensorCfg(f_number=8.0))  # the lens wins over [sensor] f_number
    assert N == pytest.approx(2.0 * 0.5 / 0.45, rel=1e-12) and "working" in source
    assert photometric_f_number(_cam(), SensorCfg(f_number=8.0)) == (8.0, "sensor.f_number")
    assert photometric_f_number(_cam(), SensorCfg())[0] == DEFAULT_F_NUMBER == 2.8


def test_vignetting_polynomial_and_its_minimum():
    """1 - r^2 + 0.5 r^4 falls to its least value at the pixel farthest out (r < 1 at every pixel centre)."""
    from render.sensor.photometry import polynomial, polynomial_minimum, radial_coordinate

    cam = _cam()  # 40 x 30, centred principal point
    r = radial_coordinate(cam)
    r_corner = math.hypot(19.5, 14.5) / 25.0  # half the diagonal of 40 x 30 is 25 px
    assert r.max() == pytest.approx(r_corner, rel=1e-12) and r[15, 20] == pytest.approx(math.hypot(0.5, 0.5) / 25.0)
    assert np.allclose(polynomial(r, [-1.0, 0.5]), 1 - r**2 + 0.5 * r**4, rtol=1e-14)
    value, where = polynomial_minimum(cam, [-1.0, 0.5])
    assert where == pytest.approx(r_corner) and value == pytest.approx(1 - r_corner**2 + 0.5 * r_corner**4, rel=1e-12)
