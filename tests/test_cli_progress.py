"""Progress on stderr: a bar for renders of several passes, nothing with --quiet."""

import json

from render.cli import main
from render.engine import core as renderer
from tests.helpers import ROOT

CONFIG = f"""
name = "progress"
[scene]
file = "{ROOT / 'scenes/cornell_box.toml'}"
[camera]
width = 32
height = 24
fov_deg = 40.0
position = [0.0, 1.0, 3.9]
look_at = [0.0, 1.0, 0.0]
[render]
spp = 16
max_depth = 2
"""


def test_multi_pass_render_shows_a_bar_and_a_summary(tmp_path, capsys, monkeypatch):
    cfg = tmp_path / "p.toml"
    cfg.write_text(CONFIG)
    # 32x24 at 16 spp is 12288 samples: 3000 per pass needs at least 5 passes
    # (8 of 2 spp: the first equal split the multijitter sampler takes exactly)
    monkeypatch.setattr(renderer, "SAMPLES_PER_PASS", 3000)
    assert main(["image", str(cfg), "--out", str(tmp_path / "a")]) == 0
    err = capsys.readouterr().err
    assert "/16 [" in err and "spp/s" in err  # tqdm's bar over the 16 samples per pixel
    assert "render: wrote 3 files to" in err
    meta = json.loads((tmp_path / "a" / "progress.json").read_text())
    passes = meta["render"]["passes"]
    assert len(passes) >= 5 and sum(passes) == 16 and len(set(meta["render"]["pass_seeds"])) == len(passes)


def test_quiet_prints_nothing(tmp_path, capsys, monkeypatch):
    cfg = tmp_path / "p.toml"
    cfg.write_text(CONFIG)
    monkeypatch.setattr(renderer, "SAMPLES_PER_PASS", 3000)
    assert main(["image", str(cfg), "--out", str(tmp_path / "b"), "--quiet"]) == 0
    captured = capsys.readouterr()
    assert captured.err == "" and captured.out == ""
