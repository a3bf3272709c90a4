"""The exit-pupil search with the engine's Dr.Jit ray test is numpy's search, bit for bit.

A frame with a new f-number or focus searches its lens's exit-pupil boxes
inside :meth:`render.engine.camera` 's lens set-up with
:func:`render.engine.pupil_search.passes` (Dr.Jit, float64) and wider bands
of grid lines. Neither may change a number: each ray's answer must be
numpy's :func:`render.camera.lens.system.sensor_rays_pass` (rays that pass, miss a
surface, are vignetted), and every box of every bin must equal the numpy
search's (itself checked against the search written out the plain way in
tests/camera/lens/test_lens_rebuild.py), exactly: a box that moved by one
rounding would change the rendered image's noise. End to end, a worker's
frames of a focus-varying dataset write the same files either way.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from render.camera.lens import paraxial
from render.camera.lens import system as lens_system
from render.camera.lens.read import read_prescription
from render.camera.lens.system import PUPIL_WAVELENGTHS_NM, LensSystem, ray_test, sensor_rays_pass
from render.engine import pupil_search
from tests.helpers import ROOT

LENSES = ROOT / "lenses"


def fresh(name, f_number, focus_m, pitch_mm=0.15, width=160, height=120):
    lens_system._CACHE.clear()
    paraxial._FASTEST.clear()
    return LensSystem.build(read_prescription(LENSES / name), f_number, focus_m, pitch_mm, width, height)


def test_each_ray_gets_numpys_answer():
    system = fresh("double_gauss_50mm.zmx", 2.0, 3.0)
    rng = np.random.default_rng(2)
    n = 30000
    R = 2.0 * system.prescription.surfaces[-1].semi_diameter_mm  # beyond the rear element: rays that miss it
    xs, xr, yr = rng.uniform(0, 20, n), rng.uniform(-R, R, n), rng.uniform(-R, R, n)
    for wavelength in PUPIL_WAVELENGTHS_NM:
        args = (system.sensor_z_mm, system.rear_z_mm, system.surfaces, system.indices(wavelength), system.refracting)
        ok = sensor_rays_pass(xs, xr, yr, *args)
        assert np.array_equal(ok, system.trace_from_sensor(xs, 0.0, xr, yr, wavelength)[2])  # numpy's test is the trace's ok
        assert np.array_equal(pupil_search.passes(xs, xr, yr, *args), ok)
        assert 0.05 < ok.mean() < 0.95  # both kinds are there
    # broadcast as the search calls it (sensor radii against grid points), and an empty batch
    args = (system.sensor_z_mm, system.rear_z_mm, system.surfaces, system.indices(), system.refracting)
    X, Y, radii = xr[:500, None], yr[:500, None], np.array([[0.0, 5.0, 17.0]])
    assert np.array_equal(pupil_search.passes(radii, X, Y, *args), sensor_rays_pass(radii, X, Y, *args))
    assert pupil_search.passes(np.zeros(0), np.zeros(0), np.zeros(0), *args).shape == (0,)


# the double Gauss wide open and focused far, stopped down and close (the search around the chief ray at f/40),
# in between; the fisheye (aspheric-free but its last bins empty: an image circle inside the sensor); the
# ISETCam lens (one index per medium)
CASES = [("double_gauss_50mm.zmx", 2.0, 4.4), ("double_gauss_50mm.zmx", 40.0, 0.6), ("double_gauss_50mm.zmx", 6.3, 2.7),
         ("double_gauss_50mm.zmx", 11.0, 3.1), ("fisheye_10mm.dat", 5.6, math.inf), ("dgauss_22deg_50mm.json", 2.8, 3.0)]


@pytest.mark.parametrize("name, f_number, focus_m", CASES)
def test_the_dr_jit_search_gives_numpys_boxes_bit_for_bit(name, f_number, focus_m):
    pitch = 0.5 if name.startswith("fisheye") else 0.15
    numpy_boxes = fresh(name, f_number, focus_m, pitch).pupil_bounds
    system = fresh(name, f_number, focus_m, pitch)
    with ray_test(pupil_search.passes, pupil_search.BAND):
        fast = system.pupil_bounds
    assert np.array_equal(fast, numpy_boxes), np.abs(fast - numpy_boxes).max()
    assert (fast[0, 1] > fast[0, 0]) and not np.isnan(fast).any()  # the centre's bin is lit
    if name.startswith("fisheye"):  # the circle ends inside the sensor: empty bins compared too
        assert not fast[-1].any()


def test_a_dataset_frame_writes_the_same_files_with_either_search(tmp_path, monkeypatch):
    """A worker's frame of a focus-varying dataset, with the Dr.Jit search and with numpy's: the same images and JSON."""
    from render.dataset.folder import DatasetFolder
    from render.dataset.plan import plan_dataset
    from render.dataset.worker import frame_job

    cfg = tmp_path / "varying.toml"
    cfg.write_text(f"""
seed = 5
[scene]
file = "{ROOT / 'scenes' / 'cornell_box.toml'}"
[camera]
model = "lens"
width = 64
height = 48
sensor_width_mm = 24.0
position = [0.0, 0.95, 3.2]
look_at = [0.1, 0.68, 0.0]
[camera.lens]
prescription = "{LENSES / 'double_gauss_50mm.zmx'}"
f_number = 2.8
focus_distance_m = 3.2
[render]
spp = 2
threads = 1
[dataset]
frames = 3
[dataset.vary]
"camera.lens.f_number" = {{ log_uniform = [2.0, 11.0] }}
"camera.lens.focus_distance_m" = {{ uniform = [2.5, 4.5] }}
""")
    plan = plan_dataset(cfg)
    files = {}
    for name, test, band in (("numpy", sensor_rays_pass, lens_system.PUPIL_BAND), ("drjit", pupil_search.passes, pupil_search.BAND)):
        monkeypatch.setattr(pupil_search, "passes", test)
        monkeypatch.setattr(pupil_search, "BAND", band)
        root = tmp_path / name
        DatasetFolder(root).prepare(plan, overwrite=True)
        for index in (1, 2):  # each frame sets its own lens up: nothing kept from the plan or the other run
            lens_system._CACHE.clear()
            frame_job(plan, index, root)
        files[name] = {p.relative_to(root): p.read_bytes() for p in sorted((root / "frames").rglob("*")) if p.is_file()}
    assert files["numpy"].keys() == files["drjit"].keys() and len(files["numpy"]) >= 6  # EXR, PNG, JSON, ... of both frames
    for path, data in files["numpy"].items():
        if path.suffix == ".json":  # the JSON's timings are the run's own
            a, b = (json.loads(x) for x in (data, files["drjit"][path]))
            for j in (a, b):
                j.pop("timings_s", None)
            assert a == b, path
        else:
            assert data == files["drjit"][path], path
