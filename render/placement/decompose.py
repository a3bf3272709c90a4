"""Convex decomposition of a render mesh (CoACD), computed once per mesh and parameters, cached on disk.

The physics engine collides convex parts; CoACD (Wei et al. 2022, the
decomposition Kubric and BlenderProc users run) cuts a mesh into parts
whose convex hulls together cover it, each within ``threshold`` of the
concavity it leaves. A mesh that is already convex is its own single part
(no CoACD run).

Cache: ``<cache_dir>/coacd/<key>.obj`` (one OBJ object per part) with ``key`` the sha256 of the
mesh's arrays, the CoACD version and the parameters; ``cache_dir`` defaults
to ``$XDG_CACHE_HOME/render`` (``~/.cache/render``). Files are written
atomically, so workers sharing the folder never read half a file.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import numpy as np

from ..errors import ConfigError, DiskError
from ..io.atomic import write_text
from .config import Decomposition
from .meshes import Mesh

#: the cache files' layout; a new one gets new keys
CACHE_FORMAT = 1


def default_cache_dir() -> Path:
    """``$XDG_CACHE_HOME/render`` (``~/.cache/render`` when unset)."""
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "render"


def _coacd_version() -> str:
    from importlib.metadata import version

    return version("coacd")


def cache_key(mesh: Mesh, params: Decomposition) -> str:
    """sha256 of the mesh arrays, CoACD's version and the parameters."""
    text = json.dumps({"mesh": mesh.sha256, "coacd": _coacd_version(), "params": params.model_dump(), "format": CACHE_FORMAT}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


def _is_convex(mesh: Mesh) -> bool:
    import trimesh

    m = trimesh.Trimesh(mesh.vertices, mesh.faces, process=True)
    return bool(m.is_watertight and m.is_convex)


def _run_coacd(mesh: Mesh, params: Decomposition) -> list[np.ndarray]:
    import coacd

    coacd.set_log_level("error")
    parts = coacd.run_coacd(
        coacd.Mesh(mesh.vertices, mesh.faces), threshold=params.threshold,
        max_convex_hull=params.max_convex_hulls if params.max_convex_hulls is not None else -1,
        resolution=params.resolution, preprocess_resolution=params.preprocess_resolution,
        mcts_iterations=params.mcts_iterations, mcts_nodes=params.mcts_nodes, mcts_max_depth=params.mcts_max_depth,
        seed=0)
    return [np.asarray(v, np.float64) for v, _ in parts]


def parts_obj(parts: list[np.ndarray], header: str | None = None) -> str:
    """A Wavefront OBJ with one object (``o``) per convex part, its hull's faces: PyBullet loads it as a compound of convex hulls.

    ``header``, when given, is the first line (a comment, without its ``#``).
    """
    from scipy.spatial import ConvexHull

    lines, base = ([f"# {header}"] if header is not None else []), 1
    for k, v in enumerate(parts):
        lines.append(f"o part{k}")
        lines += [f"v {a!r} {b!r} {c!r}" for a, b, c in v.tolist()]
        lines += [f"f {i + base} {j + base} {m + base}" for i, j, m in ConvexHull(v).simplices.tolist()]
        base += len(v)
    return "\n".join(lines) + "\n"


def read_parts(path: Path) -> list[np.ndarray]:
    """The parts' vertices from a cache file (:func:`parts_obj`'s layout)."""
    parts = []
    for line in path.read_text().splitlines():
        if line.startswith("o "):
            parts.append([])
        elif line.startswith("v "):
            parts[-1].append([float(x) for x in line.split()[1:4]])
    return [np.array(p, np.float64) for p in parts]


def _fallback_dir() -> Path:
    import tempfile

    return Path(tempfile.gettempdir()) / f"render-{os.getuid()}"


def convex_parts(mesh: Mesh, params: Decomposition, where: str, cache_dir: str | Path | None = None) -> list[np.ndarray]:
    """The convex parts of ``mesh`` (mesh frame, metres) and the cache file holding them, computed once.

    Parameters
    ----------
    mesh : Mesh
        The render mesh, unscaled (a scaled copy scales its parts).
    params : Decomposition
    where : str
        ``"<file>: <key>"`` of the asset, for the error line.
    cache_dir : str or pathlib.Path, optional
        Default :func:`default_cache_dir`; a folder that cannot be written
        falls back to ``$TMPDIR/render-<uid>``.

    Returns
    -------
    list of ndarray, shape (K_i, 3)
        Each part's vertices, as the cache file ``<cache_dir>/coacd/<key>.obj`` holds them.

    Raises
    ------
    ConfigError
        CoACD returns no part with volume (a degenerate or open sliver of a mesh).
    """
    name = f"{cache_key(mesh, params)}.obj"
    folders = [Path(cache_dir or default_cache_dir()) / "coacd", _fallback_dir() / "coacd"]
    for folder in folders:
        try:
            parts = read_parts(folder / name)
            if parts:
                return parts
        except (OSError, ValueError, IndexError):  # absent or unreadable: computed again
            pass
    try:
        parts = [mesh.vertices.copy()] if _is_convex(mesh) else _run_coacd(mesh, params)
    except RuntimeError as e:  # CoACD's C++ errors arrive as RuntimeError
        raise ConfigError(f"{where}: the mesh cannot be decomposed into convex parts (CoACD: {e})")
    parts = [p for p in parts if len(p) >= 4 and np.linalg.matrix_rank(p - p.mean(axis=0), tol=1e-9) == 3]
    if not parts:
        raise ConfigError(f"{where}: the mesh cannot be decomposed into convex parts (CoACD found no part with volume)")
    text = parts_obj(parts, f"convex parts by CoACD {_coacd_version()}, render.placement.decompose format {CACHE_FORMAT}")
    for folder in folders:
        try:
            write_text(folder / name, text)
            return read_parts(folder / name)  # the very numbers a later run reads
        except (OSError, DiskError):  # a full or read-only cache: the next folder
            continue
    raise DiskError(folders[-1] / name, "EROFS", "no cache folder can be written")
