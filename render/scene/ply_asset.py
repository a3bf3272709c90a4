"""PLY meshes (binary or ASCII; BOP models) as an :class:`~render.scene.asset_data.Asset`.

The file is checked first by :func:`render.scene.assets.ply_problem` (the
header, the size the header promises, every vertex index, finite
positions), then read here with numpy on the same header parser; trimesh,
the tests' reference, is not used so that the tests compare two readers.

* Vertices: ``x y z``; normals ``nx ny nz`` (normalised; dropped when one
  is zero or not finite, the engine then computes them); colours
  ``red green blue`` (or ``r g b``, ``diffuse_red``...): 8-bit values are
  taken as sRGB-encoded and decoded to linear, as Blender's PLY importer
  does by default and as BOP's scanned models are stored (their colours
  are camera sRGB); float colours are taken as linear. Texture
  coordinates: ``texture_u texture_v`` (BOP), ``s t`` or ``u v``, in the
  OpenGL convention of MeshLab and BOP (v up), converted to the Asset's
  (``v = 1 - v``).
* Faces: ``vertex_indices`` or ``vertex_index`` lists, polygons fan-triangulated.
* ``comment TextureFile <name>`` (MeshLab's and BOP's header convention):
  the image, relative to the PLY file, is the material's base colour (sRGB).
* One part named after the file's stem and one material: the texture, or a
  white base colour when the vertices carry colours (the colours are the
  albedo, multiplied by it), else the default grey; roughness and specular
  are Mitsuba's defaults (PLY has no material).
* ``obj_000005.ply`` (BOP's model names) sets ``bop_obj_id = 5``.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Optional

import numpy as np

from .asset_data import Asset, AssetError, MeshPart, PrincipledMaterial
from .asset_files import check_geometry, fan, load_texture, srgb_to_linear, units_scale
from .assets import _PLY_TYPES, _ply_header, ply_problem

#: BOP's model file names
BOP_NAME = re.compile(r"obj_(\d+)\.ply", re.IGNORECASE)
_UV_NAMES = (("texture_u", "texture_v"), ("s", "t"), ("u", "v"))
_COLOUR_NAMES = (("red", "green", "blue"), ("r", "g", "b"), ("diffuse_red", "diffuse_green", "diffuse_blue"))


def bop_obj_id(path: str | Path) -> Optional[int]:
    """The BOP object id of a model file name (``obj_000005.ply`` -> 5), or None."""
    match = BOP_NAME.fullmatch(Path(path).name)
    return int(match.group(1)) if match else None


def read_ply(path: str | Path, units: str = "m") -> Asset:
    """Read a PLY mesh.

    Parameters
    ----------
    path : str or pathlib.Path
    units : {"m", "cm", "mm"}
        The file's length unit (BOP models: "mm"); positions are returned in metres.

    Returns
    -------
    Asset
        One part; ``bop_obj_id`` set for a BOP model file name.

    Raises
    ------
    render.scene.asset_data.AssetError
        A broken PLY or texture file, or units that are not m, cm, mm (the message starts with ``units: ``).
    """
    path = Path(path)
    scale = units_scale(units)
    if not path.is_file():
        raise AssetError(f"no such file {path}")
    problem = ply_problem(path)
    if problem:
        raise AssetError(problem)
    data = path.read_bytes()
    fmt, elements, start = _ply_header(data)
    try:
        tables = _elements(data[start:], fmt, elements)
    except (ValueError, IndexError):  # what ply_problem does not walk: the faces of a huge file of mixed polygons
        raise AssetError("truncated or corrupt PLY data (an element's rows run past the end of the file)") from None
    vertex = tables["vertex"]
    positions = np.stack([vertex[c] for c in "xyz"], axis=1).astype(np.float64)
    check_geometry(positions)
    if not isinstance(tables.get("face"), tuple) or not len(tables["face"][0]):
        raise AssetError("PLY file without faces (a point cloud is not a surface)")
    sizes, indices = tables["face"]
    if (sizes < 3).any():
        raise AssetError(f"face {int(np.argmax(sizes < 3))}: fewer than 3 vertices")
    if indices.min() < 0 or indices.max() >= len(positions):  # checked here too: ply_problem does not walk huge mixed lists
        raise AssetError(f"face: a vertex index outside 0..{len(positions) - 1}")
    tri, _ = fan(sizes)
    faces = indices[tri].astype(np.int64)
    names = vertex.dtype.names
    normals = None
    if all(c in names for c in ("nx", "ny", "nz")):
        n = np.stack([vertex[c] for c in ("nx", "ny", "nz")], axis=1).astype(np.float64)
        length = np.linalg.norm(n, axis=1, keepdims=True)
        if np.isfinite(n).all() and (length > 0).all():
            normals = n / length
    uv = next((np.stack([vertex[a], 1.0 - vertex[b].astype(np.float64)], axis=1).astype(np.float64)
               for a, b in _UV_NAMES if a in names and b in names), None)
    colours = None
    for triple in _COLOUR_NAMES:
        if all(c in names for c in triple):
            rgb = np.stack([vertex[c] for c in triple], axis=1)
            colours = srgb_to_linear(rgb / 255.0) if rgb.dtype == np.uint8 else np.clip(rgb.astype(np.float64), 0.0, 1.0)
            break
    material = PrincipledMaterial(name=path.stem)
    texture = _texture_file(data[:start])
    if texture is not None:
        if uv is None:
            raise AssetError(f"TextureFile '{texture}' but the vertices have no texture coordinates")
        material.base_color = load_texture(path.parent / texture, f"TextureFile '{texture}'", "srgb")
    elif colours is not None:
        material.base_color = (1.0, 1.0, 1.0)
    part = MeshPart(name=path.stem, node=path.stem, node_to_asset=np.eye(4), positions=positions * scale, faces=faces,
                    normals=normals, uv0=uv, colors=colours, material=0)
    return Asset(file=path, sha256="", units=units, parts=[part], materials=[material],
                 bop_obj_id=bop_obj_id(path))


def _texture_file(header: bytes) -> Optional[str]:
    for line in header.decode("ascii", errors="replace").splitlines():
        words = line.split(None, 2)
        if len(words) == 3 and words[0] == "comment" and words[1].lower() == "texturefile":
            return words[2].strip()
    return None


def _elements(body: bytes, fmt: str, elements) -> dict:
    """Each element's data: a structured array of its scalar properties; for faces (polygon sizes, flat indices).

    The file has passed :func:`ply_problem`, so the sizes are right.
    """
    if fmt == "ascii":
        return _ascii(body, elements)
    order = "<" if fmt == "binary_little_endian" else ">"
    out, at = {}, 0
    for name, count, props in elements:
        lists = [p for p, kind in props if isinstance(kind, tuple)]
        if not lists:
            dtype = np.dtype([(p, order + _PLY_TYPES[kind]) for p, kind in props])
            out[name] = np.frombuffer(body, dtype, count, at)
            at += dtype.itemsize * count
            continue
        rows, at = _binary_rows(body, at, count, props, order)
        out[name] = _face_lists(rows) if name == "face" else None
    return out


def _binary_rows(body: bytes, at: int, count: int, props, order: str):
    """Rows of an element with list properties: {property: list of arrays} (uniform lists read at once)."""
    if len(props) == 1 and count:
        prop, (_, count_type, item_type) = props[0]
        ct, it = np.dtype(order + _PLY_TYPES[count_type]), np.dtype(order + _PLY_TYPES[item_type])
        first = int(np.frombuffer(body, ct, 1, at)[0])
        row = np.dtype([("n", ct), ("v", it, (first,))])
        if first > 0 and at + row.itemsize * count <= len(body):
            rows = np.frombuffer(body, row, count, at)
            if np.all(rows["n"] == first):  # every polygon of one size: the whole list at once
                return {prop: rows["v"].astype(np.int64)}, at + row.itemsize * count
    values: dict = {p: [] for p, _ in props}
    for _ in range(count):
        for prop, kind in props:
            if isinstance(kind, tuple):
                ct, it = np.dtype(order + _PLY_TYPES[kind[1]]), np.dtype(order + _PLY_TYPES[kind[2]])
                n = int(np.frombuffer(body, ct, 1, at)[0])
                values[prop].append(np.frombuffer(body, it, n, at + ct.itemsize).astype(np.int64))
                at += ct.itemsize + n * it.itemsize
            else:
                at += np.dtype(_PLY_TYPES[kind]).itemsize
    return values, at


def _face_lists(rows: dict) -> Optional[tuple[np.ndarray, np.ndarray]]:
    """(polygon sizes, flat vertex indices) of a face element's rows, or None without a vertex index list."""
    lists = next((rows[k] for k in ("vertex_indices", "vertex_index") if k in rows), None)
    if lists is None:
        return None
    if isinstance(lists, np.ndarray):
        return np.full(len(lists), lists.shape[1], np.int64), lists.reshape(-1)
    sizes = np.array([len(r) for r in lists], np.int64)
    return sizes, (np.concatenate(lists) if lists else np.zeros(0, np.int64))


def _ascii(body: bytes, elements) -> dict:
    lines = [line for line in body.decode("ascii", errors="replace").splitlines() if line.strip()]
    out, at = {}, 0
    for name, count, props in elements:
        block = lines[at:at + count]
        at += count
        if not any(isinstance(kind, tuple) for _, kind in props):
            values = np.array(" ".join(block).split(), np.float64).reshape(count, len(props)) if count else np.zeros((0, len(props)))
            dtype = np.dtype([(p, _PLY_TYPES[kind]) for p, kind in props])
            table = np.empty(count, dtype)
            for k, (p, _) in enumerate(props):
                table[p] = values[:, k]
            out[name] = table
            continue
        rows: dict = {p: [] for p, _ in props}
        for line in block:
            words, i = line.split(), 0
            for prop, kind in props:
                if isinstance(kind, tuple):
                    n = int(float(words[i]))
                    rows[prop].append(np.array(words[i + 1:i + 1 + n], np.float64).astype(np.int64))
                    i += 1 + n
                else:
                    i += 1
        out[name] = _face_lists(rows) if name == "face" else None
    return out
