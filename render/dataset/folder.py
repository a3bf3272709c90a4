"""A dataset's output folder: which config made it, which frames are finished.

Layout::

    dataset.json        name, config fingerprint, frame count, the config itself
    manifest.jsonl      one line per finished frame (written after its files)
    frames/             000000.exr, 000000.png, 000000.json, ... (one frame's files)
    depth/              000000.png: 16-bit planar depth in millimetres (BOP)
    transforms.json     nerfstudio
    colmap/             cameras.txt, images.txt, points3D.txt
    scene_camera.json   BOP

A frame is finished when its manifest line is there and its files exist. A
run killed at any moment leaves at worst a torn last manifest line (dropped
on the next run), temporary files of the atomic writers (deleted on the next
run) and files of a frame without a manifest line (rendered again, the same
bytes). So a rerun renders exactly the missing frames.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import ConfigError
from ..io.atomic import TMP_MARK, write_text

if TYPE_CHECKING:
    from .plan import DatasetPlan

DATASET_FILE = "dataset.json"
MANIFEST = "manifest.jsonl"
#: every name a dataset writes at its top level (what --overwrite removes)
ENTRIES = (DATASET_FILE, MANIFEST, "frames", "depth", "colmap", "transforms.json", "scene_camera.json")
#: folders that hold the atomic writers' temporary files
FOLDERS = (".", "frames", "depth", "colmap")


def _line(record: dict) -> str:
    return json.dumps(record, sort_keys=True, separators=(",", ":")) + "\n"


class DatasetFolder:
    """The output folder of one dataset.

    Parameters
    ----------
    root : pathlib.Path
    """

    def __init__(self, root):
        self.root = Path(root)
        self.manifest = self.root / MANIFEST

    # ------------------------------------------------------------ start
    def check(self, plan: DatasetPlan, overwrite: bool) -> None:
        """Refuse (ConfigError, nothing written) a folder made from another config, unless ``overwrite``."""
        if overwrite or not self.root.exists():
            return
        if not self.root.is_dir():
            raise ConfigError(f"{self.root}: --out: exists and is not a folder")
        marker = self.root / DATASET_FILE
        if marker.is_file():
            try:
                old = json.loads(marker.read_text("utf-8")).get("fingerprint")
            except (ValueError, OSError, AttributeError):
                old = None
            if old != plan.fingerprint:
                raise ConfigError(f"{marker}: fingerprint: the folder holds a dataset made from a different config "
                                  f"(or scene file); use --overwrite to replace it, or another --out")
        elif any(self.root.iterdir()):
            raise ConfigError(f"{self.root}: --out: not empty and not a dataset folder (no {DATASET_FILE}); use --overwrite to write into it")

    def prepare(self, plan: DatasetPlan, overwrite: bool) -> dict:
        """Make the folder ready and return the finished frames (index -> manifest record).

        With ``overwrite`` the dataset's own files (:data:`ENTRIES`) are removed
        first; other files in the folder are left alone.
        """
        self.check(plan, overwrite)
        if overwrite:
            for name in ENTRIES:
                path = self.root / name
                if path.is_dir():
                    shutil.rmtree(path)
                elif path.exists():
                    path.unlink()
        self.root.mkdir(parents=True, exist_ok=True)
        self._remove_temporaries()
        if not (self.root / DATASET_FILE).is_file():
            write_text(self.root / DATASET_FILE, json.dumps(
                {"name": plan.name, "fingerprint": plan.fingerprint, "frames": plan.count, "config": plan.raw}, indent=2, default=str) + "\n")
        return self._load_manifest(plan.count)

    def _remove_temporaries(self) -> None:
        for folder in FOLDERS:
            path = self.root / folder
            if path.is_dir():
                for entry in path.iterdir():
                    if entry.name.startswith(".") and TMP_MARK in entry.name and entry.is_file():
                        entry.unlink()

    def _load_manifest(self, count: int) -> dict:
        """Finished frames; a torn, duplicated or out-of-range line, or one whose files are gone, is dropped."""
        if not self.manifest.is_file():
            return {}
        finished, dropped = {}, False
        for text in self.manifest.read_text("utf-8", errors="replace").splitlines(keepends=True):
            try:
                record = json.loads(text) if text.endswith("\n") else None
                index = record["frame_index"]
                paths = [self.root / f["path"] for f in record["files"].values()]
            except (ValueError, TypeError, KeyError):
                record = None
            if record is None or not isinstance(index, int) or not 0 <= index < count or index in finished \
                    or not all(p.is_file() for p in paths):
                dropped = True
                continue
            finished[index] = record
        if dropped:
            write_text(self.manifest, "".join(_line(r) for r in finished.values()))
        return finished

    # ------------------------------------------------------------ during the run
    def write_files(self, data: dict) -> None:
        """Write a remote worker's files (relative path -> bytes), each atomically."""
        from ..io.atomic import write_bytes

        for rel, content in data.items():
            write_bytes(self.root / rel, content)

    def append(self, record: dict) -> None:
        """Add a finished frame's line (after its files are on disk), flushed to disk."""
        with open(self.manifest, "a", encoding="utf-8") as f:
            f.write(_line(record))
            f.flush()
            os.fsync(f.fileno())

    # ------------------------------------------------------------ end
    def finish(self, finished: dict) -> list:
        """Sort the manifest by frame (rewritten only if it is not in order); the records in order."""
        records = [finished[i] for i in sorted(finished)]
        text = "".join(_line(r) for r in records)
        if not self.manifest.is_file() or self.manifest.read_text("utf-8") != text:
            write_text(self.manifest, text)
        return records
