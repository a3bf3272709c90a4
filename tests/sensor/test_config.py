"""Bad sensor, ISP and raw-output settings: exit status 2, the key named, nothing written."""

from __future__ import annotations

import pytest

from render.cli import main
from tests.helpers import ROOT

BASE = f"""
[scene]
file = "{ROOT / 'scenes' / 'flat_field.toml'}"
[camera]
width = 16
height = 12
fov_deg = 40.0
position = [0.0, 0.0, 0.0]
look_at = [0.0, 0.0, 1.0]
"""

# (name, extra TOML, the dotted key the message must name)
CASES = [
    ("bit_depth_zero", "[sensor]\nbit_depth = 0", "sensor.bit_depth"),
    ("bit_depth_17", "[sensor]\nbit_depth = 17", "sensor.bit_depth"),
    ("unknown_cfa", '[sensor]\ncfa = "RGBW"', "sensor.cfa"),
    ("pitch_zero", "[sensor]\npixel_pitch_um = 0.0", "sensor.pixel_pitch_um"),
    ("pitch_negative", "[sensor]\npixel_pitch_um = -3.45", "sensor.pixel_pitch_um"),
    ("exposure_zero", "[sensor]\nexposure_s = 0.0", "sensor.exposure_s"),
    ("exposure_negative", "[sensor]\nexposure_s = -0.01", "sensor.exposure_s"),
    ("exposure_word", '[sensor]\nexposure_s = "long"', "sensor.exposure_s"),
    ("qe_above_one", "[sensor]\nquantum_efficiency = 1.2", "sensor.quantum_efficiency"),
    ("qe_zero", "[sensor]\nquantum_efficiency = 0.0", "sensor.quantum_efficiency"),
    ("full_well_zero", "[sensor]\nfull_well_e = 0", "sensor.full_well_e"),
    ("gain_negative", "[sensor]\nsystem_gain_dn_per_e = -0.4", "sensor.system_gain_dn_per_e"),
    ("gain_zero", "[sensor]\nsystem_gain_dn_per_e = 0.0", "sensor.system_gain_dn_per_e"),
    ("read_noise_negative", "[sensor]\nread_noise_e = -1.0", "sensor.read_noise_e"),
    ("dark_current_negative", "[sensor]\ndark_current_e_per_s = -1.0", "sensor.dark_current_e_per_s"),
    ("dsnu_negative", "[sensor]\ndsnu_e = -0.5", "sensor.dsnu_e"),
    ("prnu_negative", "[sensor]\nprnu = -0.01", "sensor.prnu"),
    ("prnu_one", "[sensor]\nprnu = 1.0", "sensor.prnu"),
    ("black_level_at_full_scale", "[sensor]\nbit_depth = 12\nblack_level_dn = 4095", "sensor.black_level_dn"),
    ("black_level_negative", "[sensor]\nblack_level_dn = -1", "sensor.black_level_dn"),
    ("fpn_seed_negative", "[sensor]\nfpn_seed = -1", "sensor.fpn_seed"),
    ("unknown_sensor_key", "[sensor]\ncolour = 1", "sensor.colour"),
    ("unknown_vignetting_key", "[sensor.vignetting]\ncos4 = true", "sensor.vignetting.cos4"),
    ("vignetting_polynomial_negative", "[sensor.vignetting]\nrelative_illumination = [-3.0]", "sensor.vignetting.relative_illumination"),
    ("f_number_zero", "[sensor]\nf_number = 0.0", "sensor.f_number"),
    ("transmittance_above_one", "[sensor]\nlens_transmittance = 1.5", "sensor.lens_transmittance"),
    ("transmittance_zero", "[sensor]\nlens_transmittance = 0.0", "sensor.lens_transmittance"),
    ("auto_fraction_zero", '[sensor]\nexposure_s = "auto"\nauto_exposure_fraction = 0.0', "sensor.auto_exposure_fraction"),
    ("auto_percentile_above_100", "[sensor]\nauto_exposure_percentile = 101.0", "sensor.auto_exposure_percentile"),
    ("noise_not_bool", '[sensor]\nnoise = "off"', "sensor.noise"),
    ("sensitivities_in_rgb", '[sensor]\nsensitivities = "Nikon 5100 (NPL)"', "sensor.sensitivities"),
    ("sensitivities_unknown_camera", '[render]\nvariant = "llvm_ad_spectral"\n[sensor]\nsensitivities = "Canon 1Ds"', "sensor.sensitivities"),
    ("sensitivities_missing_csv", '[render]\nvariant = "llvm_ad_spectral"\n[sensor]\nsensitivities = "nope.csv"', "sensor.sensitivities"),
    ("sensitivities_bad_csv", '[render]\nvariant = "llvm_ad_spectral"\n[sensor]\nsensitivities = "bad.csv"', "sensor.sensitivities"),
    ("dng_without_sensor", "[outputs]\ndng = true", "outputs.dng"),
    ("dng_monochrome", '[sensor]\ncfa = "none"\n[outputs]\ndng = true', "outputs.dng"),
    ("unknown_demosaic", '[sensor]\n[isp]\ndemosaic = "nearest"', "isp.demosaic"),
    ("white_balance_zero_gain", "[sensor]\n[isp]\nwhite_balance = [1.0, 0.0, 1.0]", "isp.white_balance[1]"),
    ("white_balance_word", '[sensor]\n[isp]\nwhite_balance = "auto"', "isp.white_balance"),
    ("unknown_outputs_key", "[sensor]\n[outputs]\ntiff = true", "outputs.tiff"),
]


@pytest.mark.parametrize("name, extra, key", CASES, ids=[c[0] for c in CASES])
def test_bad_sensor_setting_is_a_config_error(tmp_path, capsys, name, extra, key):
    (tmp_path / "bad.csv").write_text("wavelength_nm,r,g,b\n400,0.1,0.2\n500,0.3,0.4,0.5\n")
    cfg = tmp_path / f"{name}.toml"
    cfg.write_text(BASE + extra + "\n")
    out = tmp_path / "out"
    assert main(["image", str(cfg), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err and all(line.startswith(f"{cfg}: ") for line in err), err
    assert any(line.startswith(f"{cfg}: {key}: ") for line in err), err
    assert "Traceback" not in "\n".join(err)
    assert not out.exists()


def test_thin_lens_takes_its_f_number_from_the_lens(tmp_path, capsys):
    cfg = tmp_path / "tl.toml"
    cfg.write_text(BASE.replace('fov_deg = 40.0', 'model = "thin_lens"\nfov_deg = 40.0')
                   + "[camera.lens]\nf_number = 2.0\nfocus_distance_m = 2.0\nfocal_length_mm = 8.0\n[sensor]\nf_number = 4.0\n")
    assert main(["image", str(cfg), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    assert f"{cfg}: sensor.f_number: " in capsys.readouterr().err
    assert not (tmp_path / "out").exists()
