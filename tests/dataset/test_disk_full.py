"""Full and read-only disks: ENOSPC and EACCES at every kind of write, for `render dataset` and `render image`.

The fault is simulated where every write of the package passes
(``render.io.atomic._sync``, the flush before a finished file is renamed
into place or a manifest line counts; ``_replace``, the rename itself), for
one file of one kind at a time. The reference is a clean run of the same
config (``render.threads = 1``: bitwise repeatable). Each case must end with
exit status 1 and one line naming the folder and the cause, no temporary or
partial file (every frame file left belongs to a frame the manifest lists),
and, once the fault is gone, a rerun that makes the reference dataset byte
for byte.
"""

from __future__ import annotations

import errno
import json
import os
from pathlib import Path

import pytest

from render.cli import main
from render.dataset.run import run_dataset
from render.io import atomic
from tests.dataset.small import DATASET_KINDS, FRAME_KINDS, assert_same_dataset, files_of, reference_dataset, small_config
from tests.helpers import write

FRAMES = 4
FAULTY_FRAME = "000002"
ERRORS = {"ENOSPC": errno.ENOSPC, "EACCES": errno.EACCES}


@pytest.fixture(scope="module")
def config(tmp_path_factory):
    return small_config(tmp_path_factory.mktemp("disk"), frames=FRAMES)


@pytest.fixture(scope="module")
def reference(config):
    return reference_dataset(config, FRAMES)


def fail_at(monkeypatch, target: Path, code: str, where: str = "_sync"):
    """Make the write of ``target`` fail with ``code`` (at its flush or its rename); the calls seen."""
    real = getattr(atomic, where)
    seen = []

    def faulty(a, b):
        path = Path(b)
        if path == target:
            seen.append(path)
            raise OSError(ERRORS[code], os.strerror(ERRORS[code]))
        return real(a, b)

    monkeypatch.setattr(atomic, where, faulty)
    return seen


def assert_nothing_partial(out: Path):
    """No temporary file, no claim, and every frame file belongs to a frame the manifest lists."""
    names = files_of(out) if out.exists() else {}
    assert not [n for n in names if atomic.TMP_MARK in n], names
    assert not (out / ".claims").exists()
    listed = set()
    if "manifest.jsonl" in names:
        for line in names["manifest.jsonl"].read_text().splitlines():
            listed.update(f["path"] for f in json.loads(line)["files"].values())
    orphans = [n for n in names if n.startswith(("frames/", "depth/")) and n not in listed]
    assert not orphans, orphans


def one_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert "Traceback" not in err[0]
    return err[0]


CASES = [(kind, pattern.format(stem=FAULTY_FRAME)) for kind, pattern in FRAME_KINDS.items()] + list(DATASET_KINDS.items())


@pytest.mark.parametrize("code", sorted(ERRORS))
@pytest.mark.parametrize("kind, rel", CASES, ids=[k for k, _ in CASES])
def test_dataset_stops_cleanly_and_resumes(config, reference, tmp_path, monkeypatch, capsys, kind, rel, code):
    out = tmp_path / "out"
    seen = fail_at(monkeypatch, out / rel, code)
    assert main(["dataset", str(config), "--out", str(out), "--quiet"]) == 1
    line = one_line(capsys)
    assert seen, "the write was never attempted"
    print(line)
    assert line.startswith(f"render: cannot write to {(out / rel).parent}/: {os.strerror(ERRORS[code])} ({code}, writing {Path(rel).name})")
    assert "run the same command again to resume" in line
    assert_nothing_partial(out)
    if kind == "dataset.json":  # the first write: the folder it would have made is not left either
        assert not out.exists()
    monkeypatch.undo()  # space is back
    summary = run_dataset(config, out, quiet=True)
    assert not summary.failed
    assert_same_dataset(out, reference, FRAMES)


def test_a_failed_rename_takes_back_the_frames_other_files(config, reference, tmp_path, monkeypatch, capsys):
    """EACCES at the rename of a frame's JSON (its last file): its EXR, PNG, ... already in place are removed again."""
    out = tmp_path / "out"
    seen = fail_at(monkeypatch, out / f"frames/{FAULTY_FRAME}.json", "EACCES", where="_replace")
    assert main(["dataset", str(config), "--out", str(out), "--quiet"]) == 1
    assert seen and "Permission denied (EACCES" in one_line(capsys)
    assert not list((out / "frames").glob(f"{FAULTY_FRAME}*"))
    assert_nothing_partial(out)
    monkeypatch.undo()
    assert not run_dataset(config, out, quiet=True).failed
    assert_same_dataset(out, reference, FRAMES)


def test_local_workers_stop_on_a_full_disk_too(config, reference, tmp_path, monkeypatch, capsys):
    """Two worker processes write the frames; the manifest (this process's write) fails: the jobs in
    flight end, their files are taken back, and the run ends in one line."""
    out = tmp_path / "out"
    fail_at(monkeypatch, out / "manifest.jsonl", "ENOSPC")
    assert main(["dataset", str(config), "--out", str(out), "--quiet", "--workers", "2"]) == 1
    line = one_line(capsys)
    assert line.startswith(f"render: cannot write to {out}/: No space left on device (ENOSPC, writing manifest.jsonl)")
    assert_nothing_partial(out)
    monkeypatch.undo()
    assert not run_dataset(config, out, quiet=True).failed
    assert_same_dataset(out, reference, FRAMES)


# ---------------------------------------------------------------- render image
IMAGE = """
name = "img"
seed = 2
[scene]
file = "{scene}"
[camera]
width = 32
height = 24
fov_deg = 45.0
position = [0.0, 1.0, 3.6]
look_at = [0.0, 1.0, 0.0]
[render]
spp = 2
max_depth = 3
threads = 1
[sensor]
pixel_pitch_um = 562.5
exposure_s = 0.01
[outputs]
dng = true
"""
IMAGE_KINDS = {"exr": "img.exr", "png": "img.png", "raw": "img_raw.tiff", "dng": "img.dng", "json": "img.json"}


@pytest.fixture(scope="module")
def image_config(config):
    from tests.helpers import ROOT

    return write(config.parent / "img.toml", IMAGE.format(scene=ROOT / "scenes" / "cornell_box.toml"))


@pytest.fixture(scope="module")
def image_reference(image_config):
    out = image_config.parent / "img_reference"
    assert main(["image", str(image_config), "--out", str(out), "--quiet"]) == 0
    return out


@pytest.mark.parametrize("code", sorted(ERRORS))
@pytest.mark.parametrize("kind", sorted(IMAGE_KINDS))
def test_render_image_writes_all_files_or_none(image_config, image_reference, tmp_path, monkeypatch, capsys, kind, code):
    out = tmp_path / "nested" / "img"
    seen = fail_at(monkeypatch, out / IMAGE_KINDS[kind], code)
    assert main(["image", str(image_config), "--out", str(out), "--quiet"]) == 1
    line = one_line(capsys)
    assert seen
    assert line == (f"render: cannot write to {out}/: {os.strerror(ERRORS[code])} ({code}, writing {IMAGE_KINDS[kind]}); "
                    "no file of the frame was written")
    assert not (tmp_path / "nested").exists()  # not even the folders it made
    monkeypatch.undo()
    assert main(["image", str(image_config), "--out", str(out), "--quiet"]) == 0
    assert {n: p.read_bytes() for n, p in files_of(out).items()} == {n: p.read_bytes() for n, p in files_of(image_reference).items()}


def test_render_image_over_an_earlier_image_keeps_it_whole(image_config, image_reference, tmp_path, monkeypatch, capsys):
    """The old files of the folder stay as they were when the new frame cannot be written."""
    import shutil

    out = tmp_path / "img"
    shutil.copytree(image_reference, out)
    before = {n: p.read_bytes() for n, p in files_of(out).items()}
    fail_at(monkeypatch, out / "img.json", "ENOSPC")
    assert main(["image", str(image_config), "--out", str(out), "--quiet", "--seed", "9"]) == 1
    one_line(capsys)
    assert {n: p.read_bytes() for n, p in files_of(out).items()} == before
