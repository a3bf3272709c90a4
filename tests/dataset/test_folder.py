"""A dataset's output folder (render.dataset.folder): which frames count as finished, what a rerun may touch.

Reference: the folder's contract in its module docstring, checked on disk with
``json`` and ``pathlib``. A frame is finished only when its manifest line is
whole and its files exist; a torn, duplicated, out-of-range or orphaned line
is dropped (and the manifest rewritten without it); leftovers of the atomic
writers are deleted; a folder from another config is refused untouched.
"""

from __future__ import annotations

import json
import os
from types import SimpleNamespace

import pytest

from render.dataset.folder import DATASET_FILE, MANIFEST, DatasetFolder
from render.errors import ConfigError
from render.io.atomic import TMP_MARK


def plan(fingerprint="abc123", count=4):
    return SimpleNamespace(name="ds", fingerprint=fingerprint, count=count, raw={"seed": 1})


def record(index, root, make_files=True):
    files = {"png": {"path": f"frames/{index:06d}.png", "sha256": "0" * 64}}
    if make_files:
        (root / "frames").mkdir(parents=True, exist_ok=True)
        (root / files["png"]["path"]).write_bytes(b"png")
    return {"frame_index": index, "files": files, "seconds": 0.5}


def line(rec):
    return json.dumps(rec, sort_keys=True, separators=(",", ":")) + "\n"


def test_a_new_folder_gets_its_marker_and_no_finished_frames(tmp_path):
    folder = DatasetFolder(tmp_path / "out")
    assert folder.prepare(plan(), overwrite=False) == {}
    marker = json.loads((tmp_path / "out" / DATASET_FILE).read_text())
    assert marker == {"name": "ds", "fingerprint": "abc123", "frames": 4, "config": {"seed": 1}}


def test_a_folder_of_another_config_is_refused_untouched(tmp_path):
    root = tmp_path / "out"
    DatasetFolder(root).prepare(plan("old"), overwrite=False)
    (root / MANIFEST).write_text(line(record(0, root)))
    before = {p: p.read_bytes() for p in root.rglob("*") if p.is_file()}
    with pytest.raises(ConfigError) as e:
        DatasetFolder(root).prepare(plan("new"), overwrite=False)
    assert e.value.lines[0].startswith(f"{root / DATASET_FILE}: fingerprint: ")
    assert {p: p.read_bytes() for p in root.rglob("*") if p.is_file()} == before


def test_a_foreign_non_empty_folder_is_refused_and_overwrite_keeps_foreign_files(tmp_path):
    root = tmp_path / "out"
    root.mkdir()
    (root / "notes.txt").write_text("mine")
    (root / "frames").mkdir()
    (root / "frames" / "000000.png").write_bytes(b"stale")
    with pytest.raises(ConfigError, match="not a dataset folder"):
        DatasetFolder(root).check(plan(), overwrite=False)
    DatasetFolder(root).prepare(plan(), overwrite=True)
    assert sorted(p.name for p in root.iterdir()) == [DATASET_FILE, "notes.txt"]  # frames/ removed, notes kept
    (tmp_path / "file").write_text("x")
    with pytest.raises(ConfigError, match="not a folder"):
        DatasetFolder(tmp_path / "file").check(plan(), overwrite=False)


def test_only_whole_lines_with_their_files_count(tmp_path):
    root = tmp_path / "out"
    DatasetFolder(root).prepare(plan(), overwrite=False)
    good = [record(0, root), record(2, root)]
    orphan = record(1, root, make_files=False)  # killed after the line, files gone (or never there)
    text = (line(good[0]) + line(orphan) + line(good[1]) + line(record(2, root))  # a duplicate of frame 2
            + line(record(7, root)) + "not json\n" + line(record(3, root))[:-9])  # out of range, garbage, torn last line
    (root / MANIFEST).write_text(text)
    finished = DatasetFolder(root).prepare(plan(), overwrite=False)
    assert sorted(finished) == [0, 2]
    assert finished[0] == good[0] and finished[2] == good[1]
    # the manifest now holds exactly the lines that count
    assert (root / MANIFEST).read_text() == line(good[0]) + line(good[1])


def test_leftovers_of_the_atomic_writers_are_deleted_and_nothing_else(tmp_path):
    root = tmp_path / "out"
    DatasetFolder(root).prepare(plan(), overwrite=False)
    (root / "frames").mkdir()
    (root / "depth").mkdir()
    leftovers = [root / "frames" / f".000001{TMP_MARK}k2j3.exr", root / "depth" / f".000001{TMP_MARK}x.png",
                 root / f".transforms{TMP_MARK}q.json"]
    kept = [root / "frames" / ".keep", root / "frames" / "000000.png", root / "frames" / f"x{TMP_MARK}y.png"]
    for p in leftovers + kept:
        p.write_bytes(b"")
    DatasetFolder(root).prepare(plan(), overwrite=False)
    assert not any(p.exists() for p in leftovers)
    assert all(p.exists() for p in kept)


def test_finish_sorts_the_manifest_and_leaves_a_sorted_one_alone(tmp_path):
    root = tmp_path / "out"
    folder = DatasetFolder(root)
    folder.prepare(plan(), overwrite=False)
    recs = {i: record(i, root) for i in (2, 0, 1)}
    for rec in recs.values():  # workers finish in any order
        folder.append(rec)
    assert [json.loads(t)["frame_index"] for t in (root / MANIFEST).read_text().splitlines()] == [2, 0, 1]
    records = folder.finish(recs)
    assert [r["frame_index"] for r in records] == [0, 1, 2]
    assert (root / MANIFEST).read_text() == "".join(line(recs[i]) for i in (0, 1, 2))
    inode = os.stat(root / MANIFEST).st_ino
    folder.finish(recs)  # a rerun of a finished dataset touches no file
    assert os.stat(root / MANIFEST).st_ino == inode


def test_a_remote_workers_files_are_written_where_they_belong(tmp_path):
    root = tmp_path / "out"
    DatasetFolder(root).write_files({"frames/000003.exr": b"\x00exr", "depth/000003.png": b"png"})
    assert (root / "frames" / "000003.exr").read_bytes() == b"\x00exr"
    assert sorted(p.name for p in (root / "frames").iterdir()) == ["000003.exr"]
