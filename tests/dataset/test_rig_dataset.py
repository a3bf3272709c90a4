"""A stereo-rig dataset (configs/dataset_stereo.toml, shrunk): layout, exports read by pycolmap, resume."""

from __future__ import annotations

import json

import numpy as np
import pycolmap
import pytest
import tomllib

from render.dataset.run import run_dataset
from tests.helpers import ROOT


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("stereo")
    text = (ROOT / "configs" / "dataset_stereo.toml").read_text()
    for a, b in (('file = "../scenes/cornell_box.toml"', f'file = "{ROOT / "scenes" / "cornell_box.toml"}"'),
                 ("frames = 20", "frames = 3"), ("spp = 32", "spp = 4\nthreads = 1"),
                 ("width = 320", "width = 64"), ("height = 240", "height = 48")):
        assert a in text
        text = text.replace(a, b)
    cfg = tmp / "stereo.toml"
    cfg.write_text(text)
    assert tomllib.loads(text)["rig"]["cameras"][1]["width"] == 64
    summary = run_dataset(cfg, tmp / "out", quiet=True)
    assert not summary.failed
    return cfg, tmp / "out"


def test_every_camera_has_its_folder(dataset):
    _, out = dataset
    for cam in ("left", "right"):
        assert sorted(p.name for p in (out / "frames" / cam).glob("*.exr")) == ["000000.exr", "000001.exr", "000002.exr"]
        assert len(list((out / "depth" / cam).glob("*.png"))) == 3
    records = [json.loads(line) for line in (out / "manifest.jsonl").read_text().splitlines()]
    assert sorted(r["frame_index"] for r in records) == [0, 1, 2] and set(records[0]["cameras"]) == {"left", "right"}


def test_the_cameras_keep_the_rig_geometry_in_every_frame(dataset):
    _, out = dataset
    rig = json.loads((out / "rig.json").read_text())
    R_rel, T_rel = np.array(rig["relative"]["right"]["R"]), np.array(rig["relative"]["right"]["T"])
    np.testing.assert_allclose(T_rel, [-0.12, 0.0, 0.0], atol=1e-12)
    poses = []
    for k in range(3):
        left, right = (json.loads((out / "frames" / c / f"{k:06d}.json").read_text())["camera"] for c in ("left", "right"))
        Rl, tl, Rr, tr = (np.array(x) for x in (left["R"], left["t"], right["R"], right["t"]))
        np.testing.assert_allclose(Rr @ Rl.T, R_rel, atol=1e-12)
        np.testing.assert_allclose(tr - Rr @ Rl.T @ tl, T_rel, atol=1e-12)
        poses.append(tl)
    assert not np.allclose(poses[0], poses[1])  # the body moves between frames (an orbit of rig.position)


def test_colmap_has_one_camera_per_rig_member(dataset):
    _, out = dataset
    rec = pycolmap.Reconstruction()
    rec.read_text(str(out / "colmap"))
    names = sorted(img.name for img in rec.images.values())
    assert names == [f"{c}/{k:06d}.png" for c in ("left", "right") for k in range(3)]
    by_camera = {}
    for img in rec.images.values():
        by_camera.setdefault(img.camera_id, set()).add(img.name.split("/")[0])
    assert len(rec.cameras) == 2 and sorted(by_camera.values(), key=sorted) == [{"left"}, {"right"}]


def test_a_rerun_renders_nothing(dataset):
    cfg, out = dataset
    summary = run_dataset(cfg, out, quiet=True)
    assert summary.skipped == 3 and not summary.failed
