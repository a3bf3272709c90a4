"""A BOP model folder (``models/obj_000001.ply`` ... + ``models_info.json``) as assets by obj_id.

The BOP toolkit's layout (``docs/bop_datasets_format.md``): one PLY per
object, named ``obj_<obj_id:06d>.ply``, in millimetres, and
``models_info.json`` mapping each obj_id (a string) to ``diameter`` (the
largest distance between two vertices), ``min_x/y/z`` and ``size_x/y/z``
(mm). The obj_id of each file is kept as its BOP id in the BOP export
(:attr:`Asset.bop_obj_id`).

When ``models_info.json`` is there, it must describe the folder: an id it
names with no PLY, or a PLY it does not name, is refused (the wrong folder,
or an incomplete copy: ``bop_toolkit``'s evaluation needs both); and each
entry's box and diameter must match the mesh within 1 % of the diameter
(the file's values are the mesh's, printed to a few digits; a model in
other units or another model version is off by far more). Without it the
folder is read as it is.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .asset_data import Asset, AssetError
from .asset_import import UNITS
from .ply_asset import bop_obj_id, read_ply

#: models_info.json's box and diameter agree with the mesh to this fraction of the diameter
INFO_TOLERANCE = 0.01
_INFO_KEYS = ("min_x", "min_y", "min_z", "size_x", "size_y", "size_z")


def bop_model_files(folder: str | Path) -> dict[int, Path]:
    """``{obj_id: path}`` of the ``obj_NNNNNN.ply`` files of a model folder (or of its ``models/``)."""
    folder = Path(folder)
    if not folder.is_dir():
        raise AssetError(f"no such folder {folder}")
    if not any(folder.glob("obj_*.ply")) and (folder / "models").is_dir():
        folder = folder / "models"
    files = {}
    for path in sorted(folder.glob("obj_*.ply")):
        obj_id = bop_obj_id(path)
        if obj_id is None:
            continue
        if obj_id in files:
            raise AssetError(f"{path.name} and {files[obj_id].name} are both obj_id {obj_id}")
        files[obj_id] = path
    if not files:
        raise AssetError(f"no BOP model (obj_NNNNNN.ply) in {folder}")
    return files


def read_bop_models(folder: str | Path, units: str = "mm") -> dict[int, Asset]:
    """Read every model of a BOP model folder, checked against its ``models_info.json``.

    Parameters
    ----------
    folder : str or pathlib.Path
        The ``models/`` folder (or the dataset folder holding it).
    units : {"m", "cm", "mm"}
        The models' unit; BOP's are millimetres.

    Returns
    -------
    dict of int to Asset
        By obj_id, in increasing order; positions in metres.

    Raises
    ------
    render.scene.asset_data.AssetError
        A folder that is not a BOP model folder, or whose models_info.json
        does not describe it; a model's own problem is prefixed with its file name.
    """
    files = bop_model_files(folder)
    info_path = next(iter(files.values())).parent / "models_info.json"
    info = _read_info(info_path) if info_path.is_file() else None
    if info is not None:
        missing = sorted(set(info) - set(files))
        extra = sorted(set(files) - set(info))
        if missing:
            raise AssetError(f"models_info.json lists obj_id {', '.join(map(str, missing))} with no obj_NNNNNN.ply file")
        if extra:
            raise AssetError(f"{', '.join(files[i].name for i in extra)}: not in models_info.json")
    assets = {}
    for obj_id, path in files.items():
        try:
            assets[obj_id] = read_ply(path, units)
        except AssetError as e:
            raise AssetError(f"{path.name}: {e}") from None
        if info is not None:
            _check_info(assets[obj_id], info[obj_id], obj_id)
    return assets


def diameter(vertices: np.ndarray) -> float:
    """The largest distance between two vertices (BOP's model diameter), found among the convex hull's."""
    from scipy.spatial import ConvexHull, QhullError
    from scipy.spatial.distance import pdist

    v = np.asarray(vertices, float)
    try:
        v = v[ConvexHull(v).vertices]
    except QhullError:  # flat or degenerate: every vertex is a candidate
        pass
    return float(pdist(v).max()) if len(v) > 1 else 0.0


def _read_info(path: Path) -> dict[int, dict]:
    try:
        raw = json.loads(path.read_text("utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise AssetError(f"models_info.json: not valid JSON ({e})") from None
    if not isinstance(raw, dict):
        raise AssetError("models_info.json: not an object of obj_id -> model info")
    info = {}
    for key, entry in raw.items():
        if not key.isdigit() or not isinstance(entry, dict):
            raise AssetError(f"models_info.json: entry '{key}' is not obj_id -> {{diameter, min_x, ...}}")
        for k in ("diameter",) + _INFO_KEYS:
            if not isinstance(entry.get(k), (int, float)) or not np.isfinite(entry[k]):
                raise AssetError(f"models_info.json: obj_id {key}: '{k}' is missing or not a number")
        info[int(key)] = entry
    return info


def _check_info(asset: Asset, entry: dict, obj_id: int) -> None:
    """The mesh's box and diameter (in the file's units) against its models_info.json entry."""
    to_file = 1.0 / UNITS[asset.units]
    v = asset.parts[0].positions * to_file
    lo, size = v.min(axis=0), np.ptp(v, axis=0)
    mesh = dict(zip(_INFO_KEYS, [*lo, *size]))
    mesh["diameter"] = diameter(v)
    tolerance = INFO_TOLERANCE * max(mesh["diameter"], float(entry["diameter"]))
    for key in ("diameter",) + _INFO_KEYS:
        if abs(mesh[key] - float(entry[key])) > tolerance:
            raise AssetError(f"models_info.json: obj_id {obj_id}: {key} = {float(entry[key]):.6g} {asset.units}, "
                                     f"but {asset.file.name}'s is {mesh[key]:.6g} {asset.units}")
