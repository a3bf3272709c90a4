"""exposure_s = "auto" with a moving camera: chosen before the render, used for the ray times."""

import json

import numpy as np

from render.cli import main

CONFIG = """
name = "auto_motion"
[scene]
file = "{scene}"
[camera]
model = "pinhole"
width = 64
height = 48
fov_deg = 39.3
position = [0.0, 1.0, 3.9]
look_at = [0.0, 1.0, 0.0]
{motion}
[render]
spp = 16
max_depth = 3
threads = 1
[sensor]
exposure_s = "auto"
noise = false
"""


def _run(tmp_path, name, motion):
    from tests.helpers import ROOT

    cfg = tmp_path / f"{name}.toml"
    cfg.write_text(CONFIG.format(scene=ROOT / "scenes/cornell_box.toml", motion=motion))
    assert main(["image", str(cfg), "--out", str(tmp_path / name), "--quiet"]) == 0
    return json.loads((tmp_path / name / "auto_motion.json").read_text())


def test_auto_exposure_is_chosen_before_a_moving_render(tmp_path):
    still = _run(tmp_path, "still", "")
    # 1 mm/s: the image barely changes, so the exposure must barely change
    moving = _run(tmp_path, "moving", "[camera.motion]\nlinear_velocity_mps = [0.001, 0.0, 0.0]")
    t_still, t_moving = still["sensor"]["exposure_s"], moving["sensor"]["exposure_s"]
    # the moving frame's exposure comes from a 4-spp preview: the 99th
    # percentile of a 64x48 Cornell box at 4 vs 16 spp differs by Monte Carlo
    # noise of a few per cent, well inside 10 %
    assert abs(t_moving / t_still - 1) < 0.10
    info = moving["sensor"]["auto_exposure"]
    assert info["chosen_exposure_s"] == t_moving and info["preview_spp"] >= 4
    assert "auto_exposure" not in still["sensor"] or "preview_spp" not in still["sensor"]["auto_exposure"]


def test_auto_exposure_sets_the_ray_time_span(tmp_path):
    from render.api import load_config
    from render.frame import FramePipeline
    from tests.helpers import ROOT

    cfg = tmp_path / "c.toml"
    cfg.write_text(CONFIG.format(scene=ROOT / "scenes/cornell_box.toml", motion="[camera.motion]\nlinear_velocity_mps = [0.5, 0.0, 0.0]"))
    loaded = load_config(cfg)
    fr = FramePipeline(loaded)
    frame = fr.frame(loaded)
    chosen = frame.metadata["sensor"]["exposure_s"]
    # the camera kernel's exposure (an opaque value) is the chosen one, not 0
    assert np.isclose(float(fr.engine.sensor.exposure[0]), chosen, rtol=1e-6) and chosen > 0
