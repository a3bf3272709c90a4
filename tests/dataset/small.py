"""A small dataset for the fault tests, and how to compare two dataset folders byte for byte.

The Cornell box at 32 x 24 pixels, a few samples, ``render.threads = 1`` (so
that renders are bitwise repeatable, DESIGN.md), the sensor stage on and
every output enabled (EXR, PNG, raw TIFF, DNG, JSON, depth PNG, the three
exports): every kind of file a dataset writes.
"""

from __future__ import annotations

import json
from pathlib import Path

from render.dataset.run import run_dataset
from render.io.atomic import TMP_MARK
from tests.helpers import ROOT, write

CONFIG = """
name = "{name}"
seed = 5
[scene]
file = "{scene}"
[camera]
width = 32
height = 24
fov_deg = 45.0
position = [0.0, 1.0, 3.6]
look_at = [0.0, 1.0, 0.0]
[render]
spp = {spp}
max_depth = 3
threads = 1
[sensor]
pixel_pitch_um = 562.5
exposure_s = 0.01
[outputs]
dng = true
[dataset]
frames = {frames}
[dataset.vary]
"camera.position" = {{ orbit = {{ target = [0.0, 1.0, 0.0], radius = [3.2, 3.8], azimuth_deg = [-25.0, 25.0], elevation_deg = [0.0, 15.0] }} }}
"sensor.exposure_s" = {{ log_uniform = [0.005, 0.02] }}
"""

#: the files of one frame and of the whole dataset, by kind (what a fault test simulates a failure at)
FRAME_KINDS = {"exr": "frames/{stem}.exr", "png": "frames/{stem}.png", "raw": "frames/{stem}_raw.tiff",
               "dng": "frames/{stem}.dng", "json": "frames/{stem}.json", "depth": "depth/{stem}.png"}
DATASET_KINDS = {"dataset.json": "dataset.json", "manifest": "manifest.jsonl", "transforms": "transforms.json",
                 "colmap": "colmap/images.txt", "bop": "scene_camera.json"}


def small_config(folder: Path, frames: int = 6, spp: int = 2, name: str = "small") -> Path:
    """Write the small dataset config into ``folder``; its path."""
    text = CONFIG.format(name=name, scene=ROOT / "scenes" / "cornell_box.toml", spp=spp, frames=frames)
    return write(folder / f"{name}.toml", text)


def reference_dataset(config: Path, frames: int) -> Path:
    """Render ``config`` once, uninterrupted, into ``reference/`` beside it: what every other way of making it must equal."""
    out = config.parent / "reference"
    summary = run_dataset(config, out, quiet=True)
    assert summary.rendered == frames and not summary.failed
    return out


def files_of(root: Path) -> dict:
    """Relative name -> path of every file under ``root`` (hidden ones too)."""
    return {p.relative_to(root).as_posix(): p for p in sorted(root.rglob("*")) if p.is_file()}


def manifest_without_seconds(path: Path) -> list:
    records = [json.loads(line) for line in path.read_text().splitlines()]
    for r in records:
        assert r.pop("seconds") > 0
    return records


def assert_same_dataset(out: Path, ref: Path, frames: int) -> None:
    """``out`` holds exactly the files of ``ref``, byte for byte (the manifest but for ``seconds``), and nothing else."""
    mine, theirs = files_of(out), files_of(ref)
    assert not [name for name in mine if TMP_MARK in name], "temporary files left"
    assert not (out / ".claims").exists(), "claim files left"
    assert sorted(mine) == sorted(theirs)
    for name, path in theirs.items():
        if name == "manifest.jsonl":
            assert manifest_without_seconds(mine[name]) == manifest_without_seconds(path)
        else:
            assert mine[name].read_bytes() == path.read_bytes(), name
    lines = mine["manifest.jsonl"].read_text().splitlines()
    assert [json.loads(line)["frame_index"] for line in lines] == list(range(frames))  # one line per frame
