"""Cheap checks of a scene's asset files, so that a broken one is refused before anything renders.

Mitsuba reads meshes and textures only when it loads the scene, and a
truncated PLY, an OBJ face pointing past its vertices or a cut-off PNG then
fails the render (or, in a dataset, every frame on every worker). These
checks read each file once, without Mitsuba, and say what is wrong:

* PLY: the header (magic, format, elements, properties, ``end_header``);
  for binary files the size the header promises and, for the usual
  triangle or quad lists, every vertex index; for ASCII files every line
  of every element, and the vertex indices.
* OBJ: text, every ``v`` with 3 or 4 numbers (or 6 with a colour), every
  face with at least 3 vertices whose 1-based indices refer to vertices
  defined before it (Mitsuba's reader takes no negative or forward
  references), at least one face.
* Images (PNG, JPEG, TGA, BMP, ...): Pillow's ``verify()`` (PNG chunk CRCs)
  and a full decode (a truncated file fails there).
* OpenEXR: the whole file is read.
* Radiance RGBE (``.hdr``): the whole file is decoded (OpenCV's reader).

Results are cached by (path, size, modification time): a dataset validates
every frame's scene, and the files are read once.
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Optional

import numpy as np

from .textures import texture_problem

_cache: dict = {}

_PLY_TYPES = {"char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2", "int16": "i2", "ushort": "u2",
              "uint16": "u2", "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4", "float": "f4", "float32": "f4",
              "double": "f8", "float64": "f8"}
_IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".tga", ".bmp", ".tif", ".tiff", ".ppm", ".pgm", ".gif")
#: vertex-index lists in a binary PLY longer than this are checked by size only
_MAX_WALK = 2_000_000


def asset_problem(path: str | Path) -> Optional[str]:
    """What is wrong with the mesh or image file ``path`` (``None``: it looks fine, or is of a kind not checked)."""
    path = Path(path)
    try:
        st = path.stat()
    except OSError as e:
        return f"cannot be read ({e.strerror})"
    key = (str(path), st.st_size, st.st_mtime_ns)
    if key not in _cache:
        _cache[key] = _check(path)
    return _cache[key]


def _check(path: Path) -> Optional[str]:
    suffix = path.suffix.lower()
    try:
        if suffix == ".ply":
            return ply_problem(path)
        if suffix == ".obj":
            return obj_problem(path)
        if suffix == ".exr":
            return exr_problem(path)
        if suffix == ".hdr":
            return hdr_problem(path)
        if suffix in _IMAGE_SUFFIXES:
            return image_problem(path)
    except PermissionError as e:
        return f"cannot be read ({e.strerror})"
    except OSError as e:
        return f"cannot be read ({e.strerror or e})"
    return None


# ---------------------------------------------------------------- PLY
def _ply_header(data: bytes):
    """(format, elements [(name, count, [(prop, type) or (prop, ("list", count type, item type))])], header bytes) or a problem."""
    if not data.startswith(b"ply"):
        return "not a PLY file (it does not start with 'ply')"
    end = re.search(rb"end_header(\r\n|\n|\r)", data[:1 << 16])
    if end is None:
        return "PLY header without end_header (truncated or not a PLY file)"
    try:
        lines = data[:end.start()].decode("ascii").splitlines()
    except UnicodeDecodeError:
        return "PLY header is not ASCII text"
    fmt, elements = None, []
    for n, line in enumerate(lines[1:], start=2):
        words = line.split()
        if not words or words[0] in ("comment", "obj_info"):
            continue
        if words[0] == "format":
            if len(words) != 3 or words[1] not in ("ascii", "binary_little_endian", "binary_big_endian"):
                return f"PLY header line {n}: unknown format '{line.strip()}'"
            fmt = words[1]
        elif words[0] == "element":
            if len(words) != 3 or not words[2].isdigit():
                return f"PLY header line {n}: bad element line '{line.strip()}'"
            elements.append((words[1], int(words[2]), []))
        elif words[0] == "property":
            if not elements:
                return f"PLY header line {n}: a property before any element"
            if len(words) == 5 and words[1] == "list" and words[2] in _PLY_TYPES and words[3] in _PLY_TYPES:
                elements[-1][2].append((words[4], ("list", words[2], words[3])))
            elif len(words) == 3 and words[1] in _PLY_TYPES:
                elements[-1][2].append((words[2], words[1]))
            else:
                return f"PLY header line {n}: bad property line '{line.strip()}'"
        else:
            return f"PLY header line {n}: unknown keyword '{words[0]}'"
    if fmt is None:
        return "PLY header without a format line"
    return fmt, elements, end.end()


def ply_problem(path: Path) -> Optional[str]:
    """Check a PLY mesh: header, size, vertex indices."""
    data = path.read_bytes()
    header = _ply_header(data)
    if isinstance(header, str):
        return header
    fmt, elements, start = header
    names = {e[0]: e for e in elements}
    if "vertex" not in names or names["vertex"][1] == 0:
        return "PLY file without vertices"
    props = [p for p, _ in names["vertex"][2]]
    if not all(c in props for c in "xyz"):
        return "PLY vertices need x, y and z properties"
    n_vertex = names["vertex"][1]
    body = data[start:]
    if fmt == "ascii":
        return _ply_ascii(body, elements, n_vertex)
    return _ply_binary(body, elements, n_vertex, "<" if fmt == "binary_little_endian" else ">")


def _ply_ascii(body: bytes, elements, n_vertex: int) -> Optional[str]:
    lines = [line for line in body.decode("ascii", errors="replace").splitlines() if line.strip()]
    at = 0
    for name, count, props in elements:
        if at + count > len(lines):
            return f"truncated: the header promises {count} {name} lines, the file has {max(0, len(lines) - at)}"
        for k in range(count):
            words = lines[at + k].split()
            try:
                values = [float(w) for w in words]
            except ValueError:
                return f"{name} {k}: not numbers: '{lines[at + k].strip()[:60]}'"
            i, indices = 0, []
            for prop, kind in props:
                if isinstance(kind, tuple):
                    if i >= len(values):
                        return f"{name} {k}: fewer values than its properties"
                    n = int(values[i])
                    if prop in ("vertex_indices", "vertex_index"):
                        indices = values[i + 1:i + 1 + n]
                    i += 1 + n
                else:
                    i += 1
            if i != len(values):
                return f"{name} {k}: {len(values)} values, its properties need {i}"
            if name == "face" and any(v < 0 or v >= n_vertex or v != int(v) for v in indices):
                return f"face {k}: a vertex index outside 0..{n_vertex - 1}"
        at += count
    return None


def _ply_binary(body: bytes, elements, n_vertex: int, order: str) -> Optional[str]:
    at = 0
    for name, count, props in elements:
        lists = [(p, kind) for p, kind in props if isinstance(kind, tuple)]
        if not lists:
            dtype = np.dtype([(p, order + _PLY_TYPES[kind]) for p, kind in props])
            need = dtype.itemsize * count
            if at + need > len(body):
                return f"truncated: {name} data needs {need} bytes from byte {at} of the data, the file has {len(body) - at}"
            if name == "vertex":
                xyz = np.frombuffer(body, dtype, count, at)
                if not all(np.isfinite(xyz[c].astype(np.float64)).all() for c in "xyz"):
                    return "vertex positions that are not finite numbers"
            at += need
            continue
        if len(props) == 1 and count:  # the usual face element: one list of vertex indices
            _, (_, count_type, item_type) = props[0]
            ct, it = np.dtype(order + _PLY_TYPES[count_type]), np.dtype(order + _PLY_TYPES[item_type])
            if at + ct.itemsize > len(body):
                return f"truncated: no {name} data"
            first = int(np.frombuffer(body, ct, 1, at)[0])
            row = np.dtype([("n", ct), ("v", it, (first,))]) if first > 0 else None
            if row is not None and at + row.itemsize * count <= len(body):
                rows = np.frombuffer(body, row, count, at)
                if np.all(rows["n"] == first):  # all the same length: checked at once
                    if name == "face" and (rows["v"].min() < 0 or rows["v"].max() >= n_vertex):
                        return f"face: a vertex index outside 0..{n_vertex - 1}"
                    at += row.itemsize * count
                    continue
            if count > _MAX_WALK:
                return None  # mixed polygon sizes in a huge file: not walked
        for k in range(count):  # lists of mixed lengths, or several properties: walk the rows
            for prop, kind in props:
                if isinstance(kind, tuple):
                    ct, it = np.dtype(order + _PLY_TYPES[kind[1]]), np.dtype(order + _PLY_TYPES[kind[2]])
                    if at + ct.itemsize > len(body):
                        return f"truncated: {name} {k} of {count} is cut off"
                    n = int(np.frombuffer(body, ct, 1, at)[0])
                    at += ct.itemsize
                    if at + n * it.itemsize > len(body):
                        return f"truncated: {name} {k} of {count} is cut off"
                    if name == "face" and prop in ("vertex_indices", "vertex_index") and n:
                        v = np.frombuffer(body, it, n, at)
                        if v.min() < 0 or v.max() >= n_vertex:
                            return f"face {k}: a vertex index outside 0..{n_vertex - 1}"
                    at += n * it.itemsize
                else:
                    at += np.dtype(_PLY_TYPES[kind]).itemsize
                    if at > len(body):
                        return f"truncated: {name} {k} of {count} is cut off"
    return None


# ---------------------------------------------------------------- OBJ
def obj_problem(path: Path, relative_indices: bool = False) -> Optional[str]:
    """Check a Wavefront OBJ mesh: text, vertices, faces and their indices.

    ``relative_indices``: accept negative (relative) indices, as the OBJ
    specification does (``shape = "asset"`` reads the file itself;
    Mitsuba's reader, behind ``shape = "mesh"``, does not take them).
    """
    data = path.read_bytes()
    if b"\x00" in data[:1 << 16]:
        return "not a text OBJ file (binary data)"
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        text = data.decode("latin-1")
    counts = {"v": 0, "vt": 0, "vn": 0}
    faces = 0
    for n, line in enumerate(text.splitlines(), start=1):
        words = line.split()
        if not words or words[0].startswith("#"):
            continue
        kind = words[0]
        if kind in counts:
            need = (3, 4) if kind == "v" else (1, 2, 3) if kind == "vt" else (3,)
            if kind == "v" and len(words) == 7:  # x y z r g b: vertex colours
                need = (6,)
            if len(words) - 1 not in need:
                return f"line {n}: '{kind}' needs {' or '.join(map(str, need))} numbers (got '{line.strip()[:60]}')"
            try:
                values = [float(w) for w in words[1:]]
            except ValueError:
                return f"line {n}: '{kind}' with something that is not a number: '{line.strip()[:60]}'"
            if not all(np.isfinite(values)):
                return f"line {n}: '{kind}' with a value that is not finite"
            counts[kind] += 1
        elif kind == "f":
            if len(words) < 4:
                return f"line {n}: a face needs at least 3 vertices (got '{line.strip()[:60]}')"
            for corner in words[1:]:
                parts = corner.split("/")
                if len(parts) > 3 or not parts[0]:
                    return f"line {n}: bad face vertex '{corner}'"
                for part, what in zip(parts, ("v", "vt", "vn")):
                    if part == "" and what != "v":
                        continue
                    try:
                        i = int(part)
                    except ValueError:
                        return f"line {n}: bad face vertex '{corner}'"
                    if i < 0 and not relative_indices:  # Mitsuba's OBJ reader takes neither relative indices nor forward references
                        return f"line {n}: face vertex '{corner}': negative (relative) indices are not supported"
                    if i < 0 and -i <= counts[what]:
                        continue
                    if i <= 0 or i > counts[what]:
                        return f"line {n}: face vertex '{corner}' refers to {what} {i}, but only {counts[what]} are defined before it"
            faces += 1
    if counts["v"] == 0:
        return "OBJ file without vertices"
    if faces == 0:
        return "OBJ file without faces"
    return None


# ---------------------------------------------------------------- images
def image_problem(path: Path) -> Optional[str]:
    """Check an 8/16-bit image through Pillow: its structure (``verify``) and a full decode."""
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as im:
            im.verify()
        with Image.open(path) as im:
            im.load()
    except UnidentifiedImageError:
        return "not an image file Pillow can read"
    except (OSError, SyntaxError, ValueError) as e:  # truncated data, bad CRC, bad header
        return f"corrupt or truncated image ({e})"
    return None


def exr_problem(path: Path) -> Optional[str]:
    """Check an OpenEXR file by reading it whole."""
    import OpenEXR

    try:
        with OpenEXR.File(str(path)) as f:
            if not f.channels():
                return "an OpenEXR file without channels"
    except Exception as e:  # OpenEXR raises RuntimeError, ValueError, ...
        message = str(e).splitlines()[0] if str(e) else type(e).__name__
        return f"corrupt or truncated OpenEXR file ({message})"
    return None


def hdr_problem(path: Path) -> Optional[str]:
    """Check a Radiance RGBE file by decoding it whole (OpenCV, silenced: it logs its own errors)."""
    import cv2

    log = cv2.utils.logging
    level = log.getLogLevel()
    log.setLogLevel(log.LOG_LEVEL_SILENT)
    try:
        img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    finally:
        log.setLogLevel(level)
    if img is None:
        return "not a Radiance .hdr file, or a corrupt or truncated one"
    return None


def scene_problems(scene, overrides: Optional[dict] = None, config: Optional[str | os.PathLike] = None) -> list[str]:
    """One ``file: key: problem 'asset'`` line per broken asset of a loaded scene.

    Parameters
    ----------
    scene : render.scene.description.Scene
        As :func:`render.scene.loader.load_scene` returns it (file names resolved).
    overrides : dict, optional
        The config's ``[scene.objects]``: a file an override brought in is the config's.
    config : path-like, optional
        The config file the overrides come from.
    """
    overrides = overrides or {}
    path = scene.path
    items = []

    def origin(obj, index: int, field: str) -> tuple:
        if field in overrides.get(obj.name, {}) and config is not None:
            return config, f"scene.objects.{obj.name}"
        return path, f"objects[{index}]"

    lines = []
    for i, obj in enumerate(scene.objects):
        if getattr(obj, "shape", None) == "asset":
            lines += _asset_lines(obj, *origin(obj, i, "file"), origin(obj, i, "units"), origin(obj, i, "node"))
        elif getattr(obj, "file", None):
            where, prefix = origin(obj, i, "file")
            items.append((where, f"{prefix}.file", obj.file, None))
        material = getattr(obj, "material", None)
        if material is not None and not isinstance(material, str):
            where, prefix = origin(obj, i, "material")
            items += _material_images(material, where, f"{prefix}.material")
    for name, material in scene.materials.items():
        items += _material_images(material, path, f"materials.{name}")
    for i, light in enumerate(scene.lights):
        if getattr(light, "file", None):
            items.append((path, f"lights[{i}].file", light.file, None))
    for where, key, file, role in items:
        problem = asset_problem(file)
        if problem is None and role is not None:
            problem = texture_problem(file, *role)
        if problem:
            lines.append(f"{where}: {key}: {problem} '{file}'")
    return lines


def _asset_lines(obj, where, prefix: str, units_origin: tuple, node_origin: tuple) -> list[str]:
    """The one line of an asset file that does not read (:func:`render.scene.asset_import.read_asset`).

    ``<file>: objects[i].file: '<asset>': <problem>``; a problem with the
    units (a glTF file is metres) names ``objects[i].units`` instead, a
    ``node`` the file does not have ``objects[i].node``.
    """
    from .asset_data import AssetError
    from .asset_import import asset_problem as read_problem
    from .asset_nodes import object_asset

    problem = read_problem(obj.file, obj.units)
    if problem is None and obj.node is not None:
        try:
            object_asset(obj.file, obj.units, obj.node)
        except AssetError as e:
            node_where, node_prefix = node_origin
            return [f"{node_where}: {node_prefix}.node: '{obj.file}': {e}"]
    if problem is None:
        return []
    if problem.startswith("units: "):
        where, prefix = units_origin
        return [f"{where}: {prefix}.units: '{obj.file}': {problem[len('units: '):]}"]
    return [f"{where}: {prefix}.file: '{obj.file}': {problem}"]


def _material_images(material, where, prefix: str) -> list[tuple]:
    """``(where, key, file, role)`` of a material's images.

    ``role`` is ``(role, encoding, channel)`` of :func:`render.scene.textures.read_texture`
    for the images the scene reads itself (the principled material's, normal and bump maps);
    None for a diffuse or plastic ``color`` image, which goes to Mitsuba's reader.
    """
    items = []
    for field, tex in material.image_files():
        role = texture_role(material, field)
        spec = None if role is None else (role, getattr(tex, "encoding", None), getattr(tex, "channel", None))
        items.append((where, f"{prefix}.{field}.file", tex.file, spec))
    return items


def texture_role(material, field: str) -> Optional[str]:
    """The :mod:`render.scene.textures` role of a material's image ``field`` (None: Mitsuba reads it)."""
    if field == "normal_map":
        return "normal"
    if field == "bump_map":
        return "height"
    if field == "color":
        return None
    return "colour" if field == "base_color" else "scalar"
