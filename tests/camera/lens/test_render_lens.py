"""``render lens`` and the ``model = "lens"`` config: outputs, JSON keys, and bad input (exit 2, nothing written)."""

from __future__ import annotations

import json

import pytest

from render.cli import main
from tests.helpers import ROOT

LENS = ROOT / "lenses" / "double_gauss_50mm.zmx"
#: DESIGN.md, "Real lenses" and "Lens, second pass": the keys of `render lens --json`
JSON_KEYS = {"efl_mm", "bfl_mm", "f_number", "entrance_pupil", "exit_pupil", "distortion", "longitudinal_spherical_mm",
             "longitudinal_colour_mm", "lateral_colour_um", "relative_illumination", "transmission_axial", "transmission", "t_stop"}


def test_json_has_the_design_keys(capsys):
    assert main(["lens", str(LENS), "--f-number", "2.8", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert JSON_KEYS <= set(out)
    assert out["f_number"] == 2.8
    # the stop is solved for N in the paraxial trace (render.camera.lens.paraxial): 1e-6 of it
    assert out["efl_mm"] / out["entrance_pupil"]["diameter_mm"] == pytest.approx(2.8, rel=1e-6)
    # distortion and illumination run from the axis to the corner of the default 36 x 24 mm sensor
    assert out["distortion"][0] == [0.0, 0.0] and out["relative_illumination"][0][1] == pytest.approx(1.0)
    e = out["irradiance_per_radiance_sr"]
    # pi / (4 N^2) and pi / (1 + 4 N^2) differ by 1 / (4 N^2) relative: 3 % at f/2.8
    assert e["camera_equation"] / e["thin_lens_geometry"] == pytest.approx(1 + 1 / (4 * e["working_f_number"] ** 2), rel=1e-12)


def test_fisheye_transmission_is_null_beyond_its_image_circle(capsys):
    # no ray reaches the sensor's corner through the fisheye: no transmission there (JSON has no NaN)
    assert main(["lens", str(ROOT / "lenses" / "fisheye_10mm.dat"), "--json"]) == 0
    out = capsys.readouterr().out
    assert "NaN" not in out
    numbers = json.loads(out)
    assert numbers["relative_illumination"][-1][1] == 0.0 and numbers["transmission"][-1][1] is None
    assert 0.4 < numbers["transmission"][-2][1] < numbers["transmission"][0][1] < 1.0


def test_out_writes_the_five_pictures(tmp_path, capsys):
    assert main(["lens", str(LENS), "--out", str(tmp_path / "lens")]) == 0
    assert sorted(p.name for p in (tmp_path / "lens").iterdir()) == ["distortion.png", "ghosts.png", "illumination.png", "layout.png", "spots.png"]
    assert "EFL" in capsys.readouterr().out


@pytest.mark.parametrize("argv, says", [
    (["--f-number", "0"], "--f-number"),
    (["--f-number", "0.5"], "--f-number"),  # faster than the lens's clear apertures allow
    (["--focus-distance-m", "0.01"], "--focus-distance-m"),  # inside the lens
])
def test_bad_flags_exit_2_without_files(tmp_path, capsys, argv, says):
    out = tmp_path / "lens"
    assert main(["lens", str(LENS), *argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and says in err[0], err
    assert not out.exists()


def _config(tmp_path, lens_file, focus_m=2.0):
    cfg = tmp_path / "lens.toml"
    cfg.write_text(f"""
[scene]
file = "{ROOT / 'scenes' / 'flat_field.toml'}"
[camera]
model = "lens"
width = 32
height = 24
sensor_width_mm = 24.0
position = [0.0, 0.0, 0.0]
look_at = [0.0, 0.0, 1.0]
[camera.lens]
prescription = "{lens_file}"
f_number = 4.0
focus_distance_m = {focus_m}
[render]
spp = 1
""")
    return cfg


def test_focus_inside_the_lens_is_refused(tmp_path, capsys):
    cfg = _config(tmp_path, LENS, focus_m=0.01)
    assert main(["image", str(cfg), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "camera.lens.focus_distance_m" in err[0] and "inside the lens" in err[0], err
    assert not (tmp_path / "out").exists()


def test_unknown_glass_names_the_file_and_surface(tmp_path, capsys):
    # without the file's own n_d and V_d (which a reader falls back on, as Zemax does), the name is all there is
    text = LENS.read_text()
    assert "GLAS N-SK16 0 0 1.62041 60.32" in text
    bad = tmp_path / "bad.zmx"
    bad.write_text(text.replace("GLAS N-SK16 0 0 1.62041 60.32", "GLAS NO-SUCH-GLASS", 1))
    cfg = _config(tmp_path, bad)
    assert main(["image", str(cfg), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert str(bad) in err and "surface" in err and "NO-SUCH-GLASS" in err, err
    assert not (tmp_path / "out").exists()


def test_a_thin_lens_key_is_refused_for_a_real_lens(tmp_path, capsys):
    cfg = _config(tmp_path, LENS)
    cfg.write_text(cfg.read_text().replace("f_number = 4.0", "f_number = 4.0\nfocal_length_mm = 50.0"))
    assert main(["check", str(cfg)]) == 2
    assert "camera.lens.focal_length_mm" in capsys.readouterr().err


def _bad_cases():
    import tomllib

    folder = ROOT / "tests" / "bad_prescriptions"
    cases = tomllib.loads((folder / "cases.toml").read_text())
    return [(name, folder / c["file"], c["where"], c["says"]) for name, c in cases.items()]


@pytest.mark.parametrize("name, path, where, says", _bad_cases(), ids=[c[0] for c in _bad_cases()])
def test_bad_prescriptions_exit_2_through_both_commands(tmp_path, capsys, name, path, where, says):
    # tests/bad_prescriptions/cases.toml: one line "<file>: <where>: <says...>", exit 2, no files
    head = f"{path}: {where}: " if where else f"{path}: "
    out = tmp_path / "lens"
    assert main(["lens", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(head) and says in err[0], err
    assert not out.exists()
    cfg = _config(tmp_path, path)
    assert main(["image", str(cfg), "--out", str(tmp_path / "img")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    if path.exists():
        assert len(err) == 1 and err[0].startswith(head) and says in err[0], err
    else:  # through a config, a missing file is the config's key that names it
        assert len(err) == 1 and err[0].startswith(f"{cfg}: camera.lens.prescription: ") and str(path) in err[0], err
    assert not (tmp_path / "img").exists()
