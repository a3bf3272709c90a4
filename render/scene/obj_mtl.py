"""Wavefront OBJ + MTL files as an :class:`~render.scene.asset_data.Asset`.

The file is parsed here rather than by trimesh: trimesh's MTL reader keeps
``Kd``, ``Ka``, ``Ks``, ``Ns`` and ``map_Kd`` only (no opacity, emission,
normal or bump maps, PBR keys or map options such as ``-s``/``-o``/``-bm``),
and it skips a map it cannot open with a debug log, where a dataset needs
the error. OBJ and MTL are small line formats.

Geometry
--------
``v`` (3 or 4 numbers, or 6 with an RGB vertex colour), ``vt``, ``vn``,
``f`` with ``v``, ``v/vt``, ``v//vn`` or ``v/vt/vn`` corners (1-based;
negative indices count back from the last element defined), polygons
fan-triangulated (as trimesh and Blender do for convex polygons). One
:class:`MeshPart` per node and material: the node is the current ``g``
group (else the ``o`` object, else the file's stem), the part's name the
node's, or ``<node>.<k>`` when the node has several materials. Vertices are
the distinct (v, vt, vn) corners of the part, nothing is merged by position.
The OBJ ``v`` texture coordinate grows upwards (0 at the bottom row of the
image); the Asset's follows glTF (0 at the top): ``v_asset = 1 - v_obj``.
Vertex colours are taken as sRGB-encoded (as 8-bit colours written as
floats are) and decoded to linear.

Materials (MTL -> principled), after Blender's OBJ importer
------------------------------------------------------------
Blender's ``io/wavefront_obj/importer/obj_import_mtl.cc``
(``set_bsdf_socket_values``), so that an OBJ looks here as it does there:

=================== =========================================================
MTL                 PrincipledMaterial
=================== =========================================================
Kd / map_Kd         base_color (the map, sRGB, replaces Kd, as in Blender)
Ks                  specular = mean(Ks); without Ks: 1 if illum 2, else 0
Ns                  roughness = 1 - sqrt(clip(Ns, 0, 1000) / 1000);
                    without Ns: 0 if illum 2, else 1
Ka, illum           metallic = mean(Ka) for illum 3-8 (1 without Ka), else 0
Pr / map_Pr         roughness (replaces the Ns value)
Pm / map_Pm         metallic (replaces the Ka value)
Ps, Pc, Pcr, aniso  sheen, clearcoat, clearcoat_gloss = 1 - Pcr, anisotropic
d / Tr / map_d      opacity = d, else 1 - Tr; map_d: the image's alpha, or
                    its luminance when it has none
Tf (illum 4,6,7,9)  spec_trans = mean(Tf), with eta = Ni (Blender takes Tf
                    whatever illum is, which makes the common ``Tf 1 1 1``
                    of 3ds Max exports glass)
Ke / map_Ke         emission (the map, sRGB, replaces Ke); Ke = 0: none
norm / map_Kn       normal_map (linear RGB), normal_scale = -bm
map_Bump / bump     a tangent-space normal map when the image is one (mean
                    colour bluish: blue > 0.6, red and green near 0.5, as
                    Blender's exporter writes normal maps under map_Bump;
                    ignored beside a norm map); otherwise bump_map (luminance or -imfchan), bump_scale =
                    -bm x the file's unit in metres
=================== =========================================================

Map options: ``-s`` and ``-o`` (scale, offset) become the texture's
``uv_transform``, ``-clamp on`` its wrap mode, ``-imfchan r|g|b|m|l`` the
channel of a scalar map, ``-bm`` the bump multiplier; the others
(``-blendu``, ``-mm``, ``-t``, ...) are read and ignored. Texture files are
relative to the ``.mtl`` file.

A ``usemtl`` naming a material that no ``mtllib`` defines, a missing
``.mtl``, a map whose file is missing or cannot be decoded are errors.
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import numpy as np

from .asset_data import Asset, AssetError, MeshPart, PrincipledMaterial, Texture
from .asset_files import check_geometry, fan, load_texture, srgb_to_linear, units_scale
from .assets import obj_problem

#: MTL map options and the number of values each takes (``None``: 1 to 3 numbers)
_MAP_OPTIONS = {"-blendu": 1, "-blendv": 1, "-bm": 1, "-boost": 1, "-cc": 1, "-clamp": 1, "-imfchan": 1,
                "-mm": 2, "-texres": 1, "-type": 1, "-o": None, "-s": None, "-t": None}
_CHANNELS = {"r": "R", "g": "G", "b": "B", "m": "A", "l": "L", "z": "L"}


def read_obj(path: str | Path, units: str = "m") -> Asset:
    """Read an OBJ file and the materials of its ``mtllib`` files.

    Parameters
    ----------
    path : str or pathlib.Path
    units : {"m", "cm", "mm"}
        The file's length unit; positions are returned in metres.

    Returns
    -------
    Asset

    Raises
    ------
    render.scene.asset_data.AssetError
        A broken OBJ, MTL or texture file, or units that are not m, cm, mm (the message starts with ``units: ``).
    """
    path = Path(path)
    scale = units_scale(units)
    if not path.is_file():
        raise AssetError(f"no such file {path}")
    geo = _parse(path)
    check_geometry(geo["v"])
    library = {}
    for name in geo["mtllib"]:
        library.update(_read_mtl(path.parent / name.replace("\\", "/"), name, scale))
    materials, index = [], {}
    for _, mat_name in geo["keys"]:
        if mat_name is None or mat_name in index:
            continue
        if mat_name not in library:
            where = ", ".join(geo["mtllib"]) or "no mtllib"
            raise AssetError(f"usemtl '{mat_name}': no such material in {where}")
        index[mat_name] = len(materials)
        materials.append(library[mat_name])
    parts = _parts(geo, scale, index)
    return Asset(file=path, sha256="", units=units, parts=parts, materials=materials)


class _Refused(Exception):
    """The fast reading found the file broken: :func:`obj_problem` says how, line by line."""


def _parse(path: Path) -> dict:
    """Vertices, texture coordinates, normals and faces (corner index triples, 0-based, -1: none) by (node, material).

    One pass over the lines sorts them by kind; numbers are then converted
    in bulk by numpy. Anything it cannot take (a word that is not a number,
    an index out of range, a face of fewer than 3 corners) is reported by
    :func:`render.scene.assets.obj_problem`, which walks the file line by
    line and names the line (the messages of ``shape = "mesh"``).
    """
    data = path.read_bytes()
    if b"\x00" in data[:1 << 16]:
        raise AssetError("not a text OBJ file (binary data)")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        text = data.decode("latin-1")
    rows = {"v": [], "vt": [], "vn": []}
    kinds = {"v": 0, "vt": 1, "vn": 2, "f": 3}
    sequence = []  # the kind of every v, vt, vn and f line, in file order: the counts before each face
    faces, face_key, mtllib = [], [], []
    keys, key_index = [], {}
    obj_name = group = material = None
    current = None  # the (node, material) key index of the faces that follow (None: to be looked up)
    stem = path.stem
    for line in text.splitlines():
        words = line.split(None, 1)
        if not words:
            continue
        kind, rest = words[0], (words[1] if len(words) > 1 else "")
        if kind in kinds:
            sequence.append(kinds[kind])
            if kind == "f":
                faces.append(rest)
                if current is None:
                    key = (group or obj_name or stem, material)
                    current = key_index.setdefault(key, len(keys))
                    if current == len(keys):
                        keys.append(key)
                face_key.append(current)
            else:
                rows[kind].append(rest)
        elif kind == "usemtl":
            material, current = rest.strip() or None, None
        elif kind == "mtllib":
            mtllib.extend(n for n in _file_names(rest) if n not in mtllib)
        elif kind == "o":
            obj_name, group, current = rest.strip() or None, None, None
        elif kind == "g":
            group, current = rest.strip() or None, None
    codes = np.array(sequence, np.int8)
    is_face = codes == 3
    face_counts = np.stack([np.cumsum(codes == k)[is_face] for k in range(3)], axis=1)
    try:
        v, v_length = _numbers_of(rows["v"], (3, 4, 6))
        vt, _ = _numbers_of(rows["vt"], (1, 2, 3))
        vn, _ = _numbers_of(rows["vn"], (3,))
        sizes, corners = _corners(faces, face_counts)
    except (_Refused, ValueError):
        raise AssetError(obj_problem(path, relative_indices=True) or "not a Wavefront OBJ file this reader understands") from None
    if not len(v):
        raise AssetError("OBJ file without vertices")
    if not len(faces):
        raise AssetError("OBJ file without faces")
    colours = v[:, 3:6] if (v_length == 6).all() else None  # x y z r g b on every line (x y z w has no colour)
    return {"v": v[:, :3], "rgb": colours, "vt": _padded(vt, 2), "vn": vn, "mtllib": mtllib,
            "corners": corners, "sizes": sizes, "face_key": np.array(face_key, np.int64), "keys": keys}


def _numbers_of(rows: list[str], counts: tuple) -> tuple[np.ndarray, np.ndarray]:
    """N lines of numbers, each one of ``counts`` long, as (N, longest) float64 (shorter lines padded with 0) and each line's length."""
    if not rows:
        return np.zeros((0, max(counts))), np.zeros(0, np.int64)
    per_row = np.array([len(r.split()) for r in rows])
    if not np.isin(per_row, counts).all():
        raise _Refused
    if (per_row == per_row[0]).all():
        out = np.array(" ".join(rows).split(), np.float64).reshape(len(rows), per_row[0])
    else:  # lines of different lengths (x y z beside x y z w): one at a time
        width = int(per_row.max())
        out = np.array([[float(w) for w in r.split()] + [0.0] * (width - n) for r, n in zip(rows, per_row)], np.float64)
    if not np.isfinite(out).all():
        raise _Refused
    return out, per_row


def _padded(values: np.ndarray, width: int) -> np.ndarray:
    """``vt`` rows as (u, v): a missing v is 0, a w dropped."""
    out = np.zeros((len(values), width))
    out[:, :min(width, values.shape[1])] = values[:, :width]
    return out


def _corners(faces: list[str], counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Polygon sizes and their corners' (v, vt, vn) indices, 0-based (-1: none), every index checked."""
    if not faces:
        return np.zeros(0, np.int64), np.zeros((0, 3), np.int64)
    tokens = " ".join(faces).split()
    sizes = np.array([len(f.split()) for f in faces], np.int64)
    if (sizes < 3).any():
        raise _Refused
    counts = np.repeat(counts, sizes, axis=0)
    n_slash, double = tokens[0].count("/"), "//" in tokens[0]
    fields = {(0, False): [0], (1, False): [0, 1], (2, True): [0, 2], (2, False): [0, 1, 2]}.get((n_slash, double))
    if fields and all(t.count("/") == n_slash and ("//" in t) == double for t in tokens):  # one corner form: all at once
        ints = np.array(" ".join(tokens).replace("//", " ").replace("/", " ").split(), np.int64)
        raw = np.zeros((len(tokens), 3), np.int64)
        raw[:, fields] = ints.reshape(len(tokens), len(fields))
        return sizes, _resolved(raw, counts)
    # corner forms mixed within the file: one corner at a time
    return sizes, _resolved(np.array([_corner(t) for t in tokens], np.int64), counts)


def _corner(token: str) -> tuple[int, int, int]:
    parts = (token.split("/") + ["", ""])[:3]
    return tuple(int(p) if p else 0 for p in parts)


def _resolved(raw: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """1-based or negative (relative) OBJ indices -> 0-based, 0 (absent) -> -1; a missing vertex index or one out of range refused.

    ``counts`` are the v, vt, vn defined before each corner's face (OBJ has
    no forward references).
    """
    present = raw != 0
    out = np.where(raw > 0, raw - 1, counts + raw)
    if not present[:, 0].all() or (present & ((out < 0) | (out >= counts))).any():
        raise _Refused
    out[~present] = -1
    return out


def _file_names(rest: str) -> list[str]:
    """The file names of an ``mtllib`` line (space-separated; the whole remainder when it is one name with spaces)."""
    rest = rest.strip()
    names = rest.split()
    return names if all(n.lower().endswith(".mtl") for n in names) else [rest]


def _parts(geo: dict, scale: float, material_index: dict) -> list[MeshPart]:
    """One MeshPart per (node, material) key of the parsed file, positions in metres."""
    v = geo["v"]
    colours = None if geo["rgb"] is None else srgb_to_linear(np.clip(geo["rgb"], 0.0, 1.0))
    vt, vn = geo["vt"], geo["vn"]
    tri, poly = fan(geo["sizes"])
    tri_key = geo["face_key"][poly]
    order = np.argsort(tri_key, kind="stable")  # the triangles of each (node, material), in file order
    bounds = np.searchsorted(tri_key[order], np.arange(len(geo["keys"]) + 1))
    per_node: dict = {}
    for node, _ in geo["keys"]:
        per_node[node] = per_node.get(node, 0) + 1
    seen: dict = {}
    parts = []
    for k, (node, mat_name) in enumerate(geo["keys"]):
        corner_ids = tri[order[bounds[k]:bounds[k + 1]]]
        if not len(corner_ids):
            continue
        unique, faces = _distinct(geo["corners"][corner_ids.ravel()], len(v), len(vt), len(vn))
        uv = normals = None
        if (unique[:, 1] >= 0).all():
            uv = vt[unique[:, 1]].copy()
            uv[:, 1] = 1.0 - uv[:, 1]  # OBJ's v grows upwards, the Asset's (glTF's) downwards
        if (unique[:, 2] >= 0).all():
            n = vn[unique[:, 2]]
            length = np.linalg.norm(n, axis=1, keepdims=True)
            normals = n / length if (length > 0).all() else None
        k_in_node = seen.get(node, 0)
        seen[node] = k_in_node + 1
        parts.append(MeshPart(name=node if per_node[node] == 1 else f"{node}.{k_in_node}", node=node,
                              node_to_asset=np.eye(4), positions=v[unique[:, 0]] * scale, faces=faces,
                              normals=normals, uv0=uv, colors=None if colours is None else colours[unique[:, 0]],
                              material=None if mat_name is None else material_index[mat_name]))
    if not parts:
        raise AssetError("OBJ file without faces")
    return parts


def _distinct(triples: np.ndarray, nv: int, nt: int, nn: int) -> tuple[np.ndarray, np.ndarray]:
    """The distinct (v, vt, vn) corners (one vertex each) and the triangles as indices into them, shape (T, 3)."""
    if nv * (nt + 1) * (nn + 1) < 2 ** 62:  # one int64 key per corner: a 1-D unique, much faster than rows
        key = (triples[:, 0] * (nt + 1) + triples[:, 1] + 1) * (nn + 1) + triples[:, 2] + 1
        _, first, inverse = np.unique(key, return_index=True, return_inverse=True)
        unique = triples[first]
    else:
        unique, inverse = np.unique(triples, axis=0, return_inverse=True)
    return unique, inverse.reshape(-1, 3).astype(np.int64)


# ---------------------------------------------------------------- MTL
def _read_mtl(path: Path, name: str, scale: float) -> dict[str, PrincipledMaterial]:
    """The materials of one ``.mtl`` file, by name."""
    if not path.is_file():
        raise AssetError(f"mtllib '{name}': no such file {path}")
    data = path.read_bytes()
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        text = data.decode("latin-1")
    statements: dict[str, dict] = {}
    current = None
    for n, line in enumerate(text.splitlines(), start=1):
        words = line.split()
        if not words or words[0].startswith("#"):
            continue
        key = words[0].lower()
        if key == "newmtl":
            current = statements.setdefault(" ".join(words[1:]), {})
        elif current is not None:
            current[key] = (n, line.strip().split(None, 1)[1] if len(words) > 1 else "", words[0])
    textures: dict = {}
    return {mat: _principled(mat, s, path, scale, textures) for mat, s in statements.items()}


def _numbers(stmts: dict, key: str, mtl: Path, count: int = 1) -> Optional[list[float]]:
    """The numbers of statement ``key`` (a single value repeated to ``count``), or None when absent."""
    if key not in stmts:
        return None
    n, rest, spelt = stmts[key]
    try:
        values = [float(w) for w in rest.split()]
    except ValueError:
        raise AssetError(f"{mtl.name} line {n}: '{spelt}' needs numbers (got '{rest[:60]}')") from None
    if not values or not np.isfinite(values).all():
        raise AssetError(f"{mtl.name} line {n}: '{spelt}' needs finite numbers (got '{rest[:60]}')")
    return (values * count)[:count] if len(values) == 1 else values[:count]


def _map(stmts: dict, key: str, mtl: Path, textures: dict, encoding: str, channel: Optional[str]) -> Optional[tuple[Texture, dict]]:
    """The texture of map statement ``key`` and its options, or None when absent."""
    if key not in stmts:
        return None
    n, rest, spelt = stmts[key]
    words, options, i = rest.split(), {}, 0
    while i < len(words) and words[i].lower() in _MAP_OPTIONS:
        opt, i = words[i].lower(), i + 1
        count = _MAP_OPTIONS[opt]
        if count is None:
            values = []
            while i < len(words) and len(values) < 3 and _is_number(words[i]):
                values.append(float(words[i]))
                i += 1
            options[opt] = values
        else:
            options[opt] = words[i:i + count]
            i += count
    file = " ".join(words[i:])
    if not file:
        raise AssetError(f"{mtl.name} line {n}: '{spelt}' without a file name")
    what = f"{mtl.name} {spelt} '{file}'"
    scale_uv = (options.get("-s", []) + [1.0, 1.0])[:2]
    offset_uv = (options.get("-o", []) + [0.0, 0.0])[:2]
    # MTL's -s/-o act on OBJ coordinates (v up): uv_t = s uv + o; in the Asset's v' = 1 - v that is v'_t = s v' + (1 - s - o)
    transform = np.array([[scale_uv[0], 0.0, offset_uv[0]], [0.0, scale_uv[1], 1.0 - scale_uv[1] - offset_uv[1]], [0.0, 0.0, 1.0]])
    chan = options.get("-imfchan")
    if chan and channel is not None:
        channel = _CHANNELS.get(chan[0].lower(), channel)
    wrap = "clamp" if [w.lower() for w in options.get("-clamp", [])] == ["on"] else "repeat"
    file_path = (mtl.parent / file.replace("\\", "/"))
    cache_key = (str(file_path), encoding, channel, wrap, transform.tobytes())
    if cache_key not in textures:
        textures[cache_key] = load_texture(file_path, what, encoding, channel, wrap, transform)
    return textures[cache_key], options


def _is_number(word: str) -> bool:
    try:
        float(word)
    except ValueError:
        return False
    return True


def _bump_multiplier(options: dict, mtl: Path, key: str) -> float:
    try:
        return float(options["-bm"][0]) if options.get("-bm") else 1.0
    except ValueError:
        raise AssetError(f"{mtl.name} {key}: -bm needs a number") from None


def _looks_like_normal_map(data: np.ndarray) -> bool:
    """A tangent-space normal map's mean texel is bluish: blue near 1, red and green near 0.5 (a height map is grey)."""
    mean = data.reshape(-1, data.shape[2]).mean(axis=0) / (255.0 if data.dtype == np.uint8 else 1.0)
    return bool(data.shape[2] == 3 and mean[2] > 0.6 and abs(mean[0] - 0.5) < 0.2 and abs(mean[1] - 0.5) < 0.2
                and mean[2] - max(mean[0], mean[1]) > 0.15)


def _mean(values: Optional[list[float]]) -> Optional[float]:
    return None if values is None else float(np.mean(values))


def _principled(name: str, s: dict, mtl: Path, scale: float, textures: dict) -> PrincipledMaterial:
    """One MTL material as a principled one (the table of the module docstring)."""
    illum = int(_numbers(s, "illum", mtl)[0]) if "illum" in s else -1
    highlight, reflection, transparency = illum == 2, 3 <= illum <= 8, illum in (4, 6, 7, 9)
    m = PrincipledMaterial(name=name)
    kd = _numbers(s, "kd", mtl, 3)
    if kd is not None:
        m.base_color = tuple(float(c) for c in np.clip(kd, 0.0, 1.0))
    ks, ns, ka = _mean(_numbers(s, "ks", mtl, 3)), _numbers(s, "ns", mtl), _mean(_numbers(s, "ka", mtl, 3))
    m.specular = float(np.clip(ks, 0.0, 1.0)) if ks is not None else (1.0 if highlight else 0.0)
    m.roughness = float(1.0 - np.sqrt(np.clip(ns[0], 0.0, 1000.0) / 1000.0)) if ns is not None else (0.0 if highlight else 1.0)
    m.metallic = (float(np.clip(ka, 0.0, 1.0)) if ka is not None else 1.0) if reflection else 0.0
    for key, attr in (("pr", "roughness"), ("pm", "metallic"), ("ps", "sheen"), ("pc", "clearcoat"), ("aniso", "anisotropic")):
        value = _numbers(s, key, mtl)
        if value is not None:
            setattr(m, attr, float(np.clip(value[0], 0.0, 1.0)))
    pcr = _numbers(s, "pcr", mtl)
    if pcr is not None:
        m.clearcoat_gloss = float(1.0 - np.clip(pcr[0], 0.0, 1.0))
    d, tr = _numbers(s, "d", mtl), _numbers(s, "tr", mtl)
    if d is not None:
        m.opacity = float(np.clip(d[0], 0.0, 1.0))
    elif tr is not None:
        m.opacity = float(1.0 - np.clip(tr[0], 0.0, 1.0))
    tf = _mean(_numbers(s, "tf", mtl, 3))
    if transparency and tf is not None and tf > 0:
        m.spec_trans = float(np.clip(tf, 0.0, 1.0))
        ni = _numbers(s, "ni", mtl)
        m.eta = float(ni[0]) if ni is not None and ni[0] > 1.0 else 1.5
    ke = _numbers(s, "ke", mtl, 3)
    if ke is not None and max(ke) > 0:
        m.emission = tuple(float(c) for c in np.maximum(ke, 0.0))
    for key, attr, encoding, channel in (("map_kd", "base_color", "srgb", None), ("map_ke", "emission", "srgb", None),
                                         ("map_pr", "roughness", "linear", "L"), ("map_pm", "metallic", "linear", "L")):
        found = _map(s, key, mtl, textures, encoding, channel)
        if found:
            setattr(m, attr, found[0])
    found = _map(s, "map_d", mtl, textures, "linear", "A|L")  # alpha when the image has it (Blender's link), else grey
    if found:
        m.opacity = found[0]
    for key in ("norm", "map_kn"):
        found = _map(s, key, mtl, textures, "linear", None)
        if found:
            m.normal_map, m.normal_scale = found[0], _bump_multiplier(found[1], mtl, key)
    for key in ("map_bump", "bump"):
        found = _map(s, key, mtl, textures, "linear", None)
        if not found:
            continue
        multiplier = _bump_multiplier(found[1], mtl, key)
        if _looks_like_normal_map(found[0].data):
            if m.normal_map is None:  # else the norm / map_Kn map wins
                m.normal_map, m.normal_scale = found[0], multiplier
        else:
            m.bump_map = _map(s, key, mtl, textures, "linear", "L")[0]
            m.bump_scale = multiplier * scale
        break
    return m

