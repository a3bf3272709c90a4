"""Progress on stderr: a bar for renders of several tiles, nothing with --quiet."""

import json

from render.cli import main
from render.engine.tiles import peak_bytes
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
# the modelled peak of this frame in tiles of 4 rows: 6 tiles of 32 x 4
memory_gb = {peak_bytes(32, 24, 32 * 4) / 1e9!r}
"""


def test_tiled_render_shows_a_bar_and_a_summary(tmp_path, capsys):
    cfg = tmp_path / "p.toml"
    cfg.write_text(CONFIG)
    assert main(["image", str(cfg), "--out", str(tmp_path / "a")]) == 0
    err = capsys.readouterr().err
    assert "/6 [" in err and "tile/s" in err  # tqdm's bar over the 6 tiles
    assert "render: wrote 3 files to" in err
    meta = json.loads((tmp_path / "a" / "progress.json").read_text())
    # every pixel gets its 16 samples in one stratified pass
    assert meta["render"]["passes"] == [16] and meta["render"]["tiles"] == {"size": [32, 4], "count": 6}


def test_quiet_prints_nothing(tmp_path, capsys):
    cfg = tmp_path / "p.toml"
    cfg.write_text(CONFIG)
    assert main(["image", str(cfg), "--out", str(tmp_path / "b"), "--quiet"]) == 0
    captured = capsys.readouterr()
    assert captured.err == "" and captured.out == ""
