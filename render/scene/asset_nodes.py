"""One mesh node of an asset as an object of its own (``split = true``, ``node = "<name>"``, a glTF as the whole scene).

A node's *model frame* is its own frame made rigid: the node's matrix
``N = [L | n]`` (asset frame, metres) is split by the polar decomposition
``L = R_n P`` into a rotation ``R_n`` and a symmetric ``P`` (scale and
shear; a mirror stays in ``P``), and the node's triangles are given in the
frame ``[R_n | n]`` (``X_model = R_n^T (X_asset - n)``, i.e. ``P X_node``).
For a node without scale that is exactly the node's frame; with scale it
is the node's frame with the scale applied, as for every object
(:mod:`render.labels.geometry`).
"""

from __future__ import annotations

import functools
from dataclasses import replace

import numpy as np

from .asset_data import Asset, AssetError


def mesh_nodes(asset: Asset) -> list[str]:
    """The names of the asset's nodes that hold triangles, in the order of their parts."""
    return list(dict.fromkeys(p.node for p in asset.parts))


def rigid_part(matrix: np.ndarray) -> np.ndarray:
    """``[R_n | n]`` (4, 4) of an affine ``matrix``: the rotation of its polar decomposition and its translation."""
    u, _, vt = np.linalg.svd(matrix[:3, :3])
    if np.linalg.det(u @ vt) < 0:  # a mirror: keep the rotation, leave the reflection in the symmetric part
        u = u @ np.diag([1.0, 1.0, -1.0])
    out = np.eye(4)
    out[:3, :3] = u @ vt
    out[:3, 3] = matrix[:3, 3]
    return out


@functools.lru_cache(maxsize=256)
def node_asset(asset: Asset, node: str) -> tuple[np.ndarray, Asset]:
    """``(frame, asset)``: the node's model frame in the asset frame (4, 4, rigid) and its parts in that frame.

    Raises
    ------
    AssetError
        When the asset has no mesh node of that name.
    """
    parts = [p for p in asset.parts if p.node == node]
    if not parts:
        raise AssetError(f"no mesh node {node!r} (its mesh nodes: {', '.join(mesh_nodes(asset))})")
    frame = rigid_part(parts[0].node_to_asset)
    rot, shift = frame[:3, :3], frame[:3, 3]
    moved = []
    for p in parts:
        tangents = None if p.tangents is None else np.concatenate([p.tangents[:, :3] @ rot, p.tangents[:, 3:]], axis=1)
        moved.append(replace(p, node_to_asset=np.eye(4), positions=(p.positions - shift) @ rot,
                             normals=None if p.normals is None else p.normals @ rot, tangents=tangents))
    return frame, replace(asset, parts=moved, lights=[])


def object_asset(file, units: str, node: str | None) -> Asset:
    """What an asset object renders: the file's whole asset, or one node of it in the node's model frame."""
    from .asset_import import read_asset

    asset = read_asset(file, units)
    return asset if node is None else node_asset(asset, node)[1]
