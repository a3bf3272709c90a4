"""Atomic writes (render.io.atomic): a reader sees the old file or the new one, never a part; no leftovers.

The reference is the file system itself: what is on disk after the writer
returned, or raised, is listed and read back with plain ``pathlib``.
"""

from __future__ import annotations

import os
import stat

import pytest

from render.io.atomic import TMP_MARK, atomic_path, write_bytes, write_text


def listing(folder):
    return sorted(p.name for p in folder.iterdir())


def test_write_bytes_creates_folders_and_leaves_only_the_file(tmp_path):
    target = tmp_path / "a" / "b" / "frame.bin"
    data = bytes(range(256)) * 1000
    write_bytes(target, data)
    assert target.read_bytes() == data
    assert listing(target.parent) == ["frame.bin"]  # the temporary file was renamed, not copied


def test_a_writer_that_raises_leaves_the_old_file_and_no_temporary(tmp_path):
    target = tmp_path / "table.csv"
    target.write_text("old\n")
    seen = {}
    with pytest.raises(RuntimeError, match="disk full"):
        with atomic_path(target) as tmp:
            seen["tmp"] = tmp
            tmp.write_text("half a new fi")  # a partial write, then the writer fails
            raise RuntimeError("disk full")
    assert target.read_text() == "old\n"
    assert not seen["tmp"].exists()
    assert listing(tmp_path) == ["table.csv"]


def test_a_writer_that_raises_before_any_file_exists_leaves_nothing(tmp_path):
    with pytest.raises(KeyboardInterrupt):  # BaseException too: a Ctrl-C mid-write
        with atomic_path(tmp_path / "new.png"):
            raise KeyboardInterrupt
    assert listing(tmp_path) == []


def test_the_temporary_keeps_the_suffix_and_is_recognisable(tmp_path):
    """Writers that pick the format from the suffix (Pillow, OpenEXR) get it; leftovers carry TMP_MARK."""
    with atomic_path(tmp_path / "000001.exr") as tmp:
        assert tmp.parent == tmp_path
        assert tmp.suffix == ".exr"
        assert tmp.name.startswith(".000001" + TMP_MARK)
        # until the block ends the target does not exist: readers never see a partial file
        assert not (tmp_path / "000001.exr").exists()
        tmp.write_bytes(b"x")
    assert (tmp_path / "000001.exr").read_bytes() == b"x"


def test_replacing_a_file_swaps_it_whole(tmp_path):
    target = tmp_path / "manifest.jsonl"
    write_text(target, "first\n")
    inode = target.stat().st_ino
    write_text(target, "second, longer than the first\n")
    assert target.read_text(encoding="utf-8") == "second, longer than the first\n"
    assert target.stat().st_ino != inode  # a new file renamed over the old one, not rewritten in place


def test_text_is_utf8(tmp_path):
    write_text(tmp_path / "t.txt", "f/2.8 \u00b5m \u2192 \u221e")
    assert (tmp_path / "t.txt").read_bytes() == "f/2.8 \u00b5m \u2192 \u221e".encode("utf-8")


def test_file_mode_is_what_open_would_give(tmp_path):
    """mkstemp makes 0o600 files; the result must have the mode a plain open() gives under the umask."""
    plain = tmp_path / "plain"
    plain.write_bytes(b"")
    write_bytes(tmp_path / "atomic", b"")
    mode = stat.S_IMODE(os.stat(tmp_path / "atomic").st_mode)
    print(f"atomic file mode {mode:o}, plain open() {stat.S_IMODE(plain.stat().st_mode):o}")
    assert mode == stat.S_IMODE(plain.stat().st_mode)
