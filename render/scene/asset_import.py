"""The one front door for asset files: :func:`read_asset` picks the reader by the file's suffix.

========  ==========================================
suffix    reader
========  ==========================================
.glb      :func:`render.scene.gltf.read_gltf`
.gltf     :func:`render.scene.gltf.read_gltf`
.obj      :func:`render.scene.obj_mtl.read_obj` (+ its .mtl)
.ply      :func:`render.scene.ply_asset.read_ply`
========  ==========================================

Readers are imported when first used. A file is read once per (path, size,
modification time, units): a dataset validates and renders every frame's
scene, and each asset is decoded once. The :class:`Asset` carries the
SHA-256 of the file's bytes (the frame's JSON records it), taken here in a
thread while the reader reads (the readers leave it empty).
"""

from __future__ import annotations

import hashlib
import importlib
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from .asset_data import Asset, AssetError

#: suffix -> (module, function): the reader of each kind of asset file
READERS = {
    ".glb": ("render.scene.gltf", "read_gltf"),
    ".gltf": ("render.scene.gltf", "read_gltf"),
    ".obj": ("render.scene.obj_mtl", "read_obj"),
    ".ply": ("render.scene.ply_asset", "read_ply"),
}
#: the units an asset's ``units`` key takes, in metres
UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}

_cache: dict = {}


def sha256_of(path: Path) -> str:
    """The SHA-256 hex digest of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def read_asset(path: str | Path, units: str = "m") -> Asset:
    """Read an asset file into an :class:`Asset`, once per file version and units.

    Parameters
    ----------
    path : str or pathlib.Path
        A ``.glb``, ``.gltf``, ``.obj`` or ``.ply`` file.
    units : {"m", "cm", "mm"}
        The units the file's coordinates are in (glTF: "m" only).

    Raises
    ------
    AssetError
        One line saying what is wrong (the caller names the file and the key).
    """
    path = Path(path)
    if units not in UNITS:
        raise AssetError(f"units: must be one of {', '.join(UNITS)} (got {units!r})")
    reader = READERS.get(path.suffix.lower())
    if reader is None:
        raise AssetError(f"not an asset file: the suffix must be one of {', '.join(READERS)} (got '{path.suffix}')")
    try:
        st = path.stat()
    except OSError as e:
        raise AssetError(f"cannot be read ({e.strerror})")
    key = (str(path.resolve()), st.st_size, st.st_mtime_ns, units)
    if key not in _cache:
        module, name = reader
        try:
            read = getattr(importlib.import_module(module), name)
        except ModuleNotFoundError as e:
            if e.name != module:
                raise
            raise AssetError(f"{path.suffix} assets are not supported yet (no reader {module})")
        try:
            with ThreadPoolExecutor(max_workers=1) as pool:
                digest = pool.submit(sha256_of, path)  # hashlib releases the GIL: the file is hashed while it is read
                asset = read(path, units)
                asset.sha256 = digest.result()
            _cache[key] = asset
        except OSError as e:
            raise AssetError(f"cannot be read ({e.strerror or e})")
        except RecursionError:
            raise AssetError("nested too deeply")
    return _cache[key]


def asset_problem(path: str | Path, units: str = "m") -> str | None:
    """What is wrong with an asset file (``None``: it reads), for ``render check``."""
    try:
        read_asset(path, units)
    except AssetError as e:
        return str(e)
    return None
