"""Read a glTF 2.0 file (``.glb``, ``.gltf`` with external or data-URI buffers) into an :class:`~render.scene.asset_data.Asset`.

The file is parsed by pygltflib (its GLB chunks, its JSON, its buffers:
``binary_blob``, ``load_file_uri``; data URIs of any media type by
:func:`data_uri`); accessors are numpy views of those bytes (strides,
offsets and bounds checked). What is read, and how:

* The default scene (``scene``, else the first of ``scenes``, else every
  node that is no node's child), its node tree composed as the glTF spec
  says: a node's ``matrix`` (column-major), or ``T * R * S`` of its
  ``translation``, ``rotation`` (unit quaternion x, y, z, w) and ``scale``;
  a child's frame is ``parent * local``. A node whose world matrix has a
  negative determinant has its triangles' winding flipped (so that they
  stay counter-clockwise from the front) and its tangents' handedness too.
* Every primitive of mode TRIANGLES (4), TRIANGLE_STRIP (5) or
  TRIANGLE_FAN (6), indexed or not (strips and fans become triangle lists
  with the spec's vertex order); POINTS and LINES primitives are skipped,
  and a file with no triangles at all is refused.
* Attributes ``POSITION``, ``NORMAL``, ``TANGENT``, ``TEXCOORD_0``,
  ``TEXCOORD_1``, ``COLOR_0`` (RGB; its alpha is ignored), float or
  normalised integers, sparse accessors included. Normals go through the
  inverse transpose of the node's matrix.
* Without ``NORMAL`` the mesh has none (the renderer shades it flat, as the
  spec asks); without ``TANGENT`` but with a normal map, tangents are
  generated per vertex from the UVs (:func:`vertex_tangents`) when
  :attr:`MeshPart.tangents` is first read (the renderer reads none).
* The metallic-roughness material onto :class:`PrincipledMaterial`
  (:func:`_material`); a primitive without a material gets the spec's
  default material (white, metallic 1, roughness 1).

Images (8-bit RGB and RGBA PNG by libpng through imagecodecs, every other
kind by Pillow) are decoded in a thread pool while the meshes are read (the
decoders release the GIL); the result is the same as read in order. glTF is always metres (DESIGN.md), so the only ``units`` it
takes is "m".
Anything wrong with the file raises :class:`AssetError` with one line that
names the place in the file (``meshes[0].primitives[1].indices: ...``).
"""

from __future__ import annotations

import base64
import binascii
import functools
import json
import math
import os
import struct
import urllib.parse
import warnings
from pathlib import Path
from typing import Optional

import numpy as np

from .asset_data import Asset, AssetError, MeshPart, PrincipledMaterial, Texture

#: extensions whose data we decode (or that change nothing we render)
SUPPORTED_EXTENSIONS = frozenset({
    "KHR_materials_emissive_strength", "KHR_materials_transmission", "KHR_materials_ior",
    "KHR_materials_clearcoat", "KHR_materials_sheen", "KHR_materials_specular", "KHR_texture_transform",
    "KHR_lights_punctual", "KHR_mesh_quantization",
})
_COMPONENTS = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}
_WIDTHS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
_WRAP = {33071: "clamp", 33648: "mirror", 10497: "repeat"}
_TRIANGLE_MODES = {4, 5, 6}


def srgb_to_linear(c: np.ndarray) -> np.ndarray:
    """The sRGB EOTF (IEC 61966-2-1) of values in [0, 1]."""
    c = np.asarray(c, np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_num(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


class _Reader:
    """One glTF file being read: its JSON (pygltflib objects), buffers and decoded images."""

    def __init__(self, path: Path):
        import pygltflib

        self.path = path
        with warnings.catch_warnings():  # pygltflib warns about what it cannot identify; we check it below
            warnings.simplefilter("ignore")
            if path.suffix.lower() == ".glb":
                data = path.read_bytes()
                self._check_glb(data)
                try:
                    json_end = 20 + struct.unpack("<I", data[12:16])[0]
                    schema_types(json.loads(data[20:json_end].decode("utf-8")))
                    # pygltflib reads the header and the JSON chunk; the binary chunk stays a view of the file's bytes
                    # (pygltflib's own reading copies it, tens of MB for a big mesh)
                    self.g = pygltflib.GLTF2.load_from_bytes(data[:8] + struct.pack("<I", json_end) + data[12:json_end])
                    if self.g is not None:
                        self._binary_chunk(data, json_end)
                except AssetError:
                    raise
                except (ValueError, KeyError, TypeError, UnicodeDecodeError, struct.error) as e:
                    raise AssetError(f"not a valid GLB file ({_reason(e)})")
            else:
                try:
                    text = path.read_bytes().decode("utf-8-sig")
                    schema_types(json.loads(text))  # pygltflib's own reader names neither the place of a syntax error nor of a wrong type
                    self.g = pygltflib.GLTF2.gltf_from_json(text)
                except UnicodeDecodeError:
                    raise AssetError("not a glTF file (not UTF-8 JSON text)")
                except AssetError:
                    raise
                except json.JSONDecodeError as e:
                    raise AssetError(f"not a glTF file (JSON syntax error at line {e.lineno}, column {e.colno})")
                except (ValueError, KeyError, TypeError, AttributeError) as e:
                    raise AssetError(f"not a glTF file ({_reason(e)})")
        if self.g is None:
            raise AssetError("a GLB file without a JSON chunk")
        self.g._path = path.parent
        self._buffers: dict[int, bytes] = {}
        self._images: dict[int, np.ndarray] = {}
        self._pending: dict = {}  # image index -> the future decoding it
        self._lists()
        version = str(getattr(self.g.asset, "version", "") or "")
        if not version.startswith("2."):
            raise AssetError(f"asset.version: glTF {version or '(none)'}; only glTF 2.x is read")
        required = self.g.extensionsRequired or []
        if not isinstance(required, list):
            raise AssetError("extensionsRequired: must be an array of names")
        unknown = [e for e in required if e not in SUPPORTED_EXTENSIONS]
        if unknown:
            raise AssetError(f"extensionsRequired: {', '.join(map(str, unknown))}: not supported (it is decoded by no reader here; "
                             "re-export the file without it)")

    @staticmethod
    def _check_glb(data: bytes) -> None:
        """The GLB header's magic, version and length (a cut-off download is refused here)."""
        if len(data) < 20 or data[:4] != b"glTF":
            raise AssetError("not a GLB file (no 'glTF' magic and header)")
        version, length = struct.unpack("<II", data[4:12])
        if version != 2:
            raise AssetError(f"GLB version {version}; only version 2 is read")
        if length > len(data):
            raise AssetError(f"truncated GLB file: its header says {length} bytes, the file has {len(data)}")
        chunk = struct.unpack("<I", data[12:16])[0]
        if 20 + chunk > len(data):
            raise AssetError(f"truncated GLB file: its JSON chunk needs {chunk} bytes, the file has {len(data) - 20}")

    def _binary_chunk(self, data: bytes, index: int) -> None:
        """The GLB chunks after the JSON one (from byte ``index``): the last BIN chunk is the binary blob, other kinds are skipped."""
        length = struct.unpack("<I", data[8:12])[0]
        while index < length:
            size, kind = struct.unpack("<I4s", data[index:index + 8])
            if kind == b"BIN\x00":
                self.g.set_binary_blob(memoryview(data)[index + 8:index + 8 + size])
            index += 8 + size

    def _lists(self) -> None:
        """Each top-level array the reader walks must be an array of objects (the schema's first rule)."""
        for name in ("accessors", "bufferViews", "buffers", "meshes", "nodes", "materials", "textures", "images",
                     "samplers", "scenes"):
            value = getattr(self.g, name)
            if value is None:
                setattr(self.g, name, [])
            elif not isinstance(value, list) or any(isinstance(v, (str, int, float, list)) for v in value):
                raise AssetError(f"{name}: must be an array of objects")

    # ------------------------------------------------------------ JSON checks
    def index(self, value, array: str, key: str) -> int:
        """``value`` as an index into the top-level array ``array``, else an error at ``key``."""
        n = len(getattr(self.g, array))
        if not _is_int(value):
            raise AssetError(f"{key}: must be an index into {array} (an integer), got {value!r}")
        if not 0 <= value < n:
            raise AssetError(f"{key}: index {value} out of range ({array} has {n})")
        return value

    @staticmethod
    def numbers(value, n: int, key: str, default) -> np.ndarray:
        """``value`` as ``n`` finite numbers (``default`` when absent)."""
        if value is None:
            return np.asarray(default, np.float64)
        if not isinstance(value, list) or len(value) != n or not all(_is_num(v) for v in value):
            raise AssetError(f"{key}: must be an array of {n} finite numbers, got {value!r}")
        return np.asarray(value, np.float64)

    @staticmethod
    def number(value, key: str, default: float, lo: float = -math.inf, hi: float = math.inf) -> float:
        if value is None:
            return default
        if not _is_num(value) or not lo <= value <= hi:
            raise AssetError(f"{key}: must be a number in [{lo:g}, {hi:g}], got {value!r}")
        return float(value)

    # ------------------------------------------------------------ buffers and accessors
    def buffer(self, i: int) -> bytes:
        if i in self._buffers:
            return self._buffers[i]
        buf = self.g.buffers[i]
        uri, key = buf.uri, f"buffers[{i}]"
        if uri is None:
            blob = self.g.binary_blob()
            if i != 0 or blob is None:
                raise AssetError(f"{key}: no uri, and {'the file is not a GLB' if blob is None else 'only buffer 0 is the GLB binary chunk'}")
            data = blob
        elif not isinstance(uri, str):
            raise AssetError(f"{key}.uri: must be a string, got {uri!r}")
        elif uri.startswith("data:"):
            data = data_uri(uri, f"{key}.uri")
        else:
            name = urllib.parse.unquote(uri)
            if not (self.path.parent / name).is_file():
                raise AssetError(f"{key}.uri: missing file '{self.path.parent / name}'")
            data = self.g.load_file_uri(name)
        length = buf.byteLength
        if not _is_int(length) or length < 0:
            raise AssetError(f"{key}.byteLength: must be an integer >= 0, got {length!r}")
        if len(data) < length:
            raise AssetError(f"{key}: holds {len(data)} bytes, its byteLength says {length} (truncated)")
        self._buffers[i] = data
        return data

    def view(self, i: int, key: str) -> tuple[bytes, int, int, Optional[int]]:
        """(buffer bytes, start, length, byteStride) of bufferView ``i``, bounds checked."""
        bv = self.g.bufferViews[self.index(i, "bufferViews", key)]
        vkey = f"bufferViews[{i}]"
        data = self.buffer(self.index(bv.buffer, "buffers", f"{vkey}.buffer"))
        offset, length = bv.byteOffset or 0, bv.byteLength
        if not _is_int(offset) or offset < 0 or not _is_int(length) or length < 0:
            raise AssetError(f"{vkey}: byteOffset and byteLength must be integers >= 0")
        if offset + length > len(data):
            raise AssetError(f"{vkey}: bytes {offset}..{offset + length} lie beyond its buffer's {len(data)} bytes")
        stride = bv.byteStride
        if stride is not None and (not _is_int(stride) or not 4 <= stride <= 252):
            raise AssetError(f"{vkey}.byteStride: must be an integer in 4..252, got {stride!r}")
        return data, offset, length, stride

    def accessor(self, i, key: str) -> np.ndarray:
        """Accessor ``i`` as an array (count, width): float64 when normalised or float, else its integer type."""
        i = self.index(i, "accessors", key)
        acc, akey = self.g.accessors[i], f"accessors[{i}]"
        if acc.componentType not in _COMPONENTS:
            raise AssetError(f"{akey}.componentType: {acc.componentType!r} is not a glTF component type")
        if acc.type not in _WIDTHS:
            raise AssetError(f"{akey}.type: {acc.type!r} is not a glTF accessor type")
        count = acc.count
        if not _is_int(count) or count < 1:
            raise AssetError(f"{akey}.count: must be an integer >= 1, got {count!r}")
        dtype, width = np.dtype(_COMPONENTS[acc.componentType]).newbyteorder("<"), _WIDTHS[acc.type]
        if acc.bufferView is None:
            out = np.zeros((count, width), dtype)
        else:
            data, start, length, stride = self.view(acc.bufferView, f"{akey}.bufferView")
            offset = acc.byteOffset or 0
            if not _is_int(offset) or offset < 0:
                raise AssetError(f"{akey}.byteOffset: must be an integer >= 0")
            element = dtype.itemsize * width
            stride = stride or element
            need = offset + stride * (count - 1) + element
            if need > length:
                raise AssetError(f"{akey}: {count} elements need {need} bytes of bufferViews[{acc.bufferView}], which has {length}")
            out = np.ndarray((count, width), dtype, buffer=data, offset=start + offset, strides=(stride, dtype.itemsize))
        if acc.sparse is not None:
            out = out.copy()  # the buffer's bytes are read-only
            self._sparse(out, acc.sparse, akey)
        if acc.normalized:
            if dtype.kind == "f" or dtype.itemsize == 4:
                raise AssetError(f"{akey}.normalized: only byte and short components are normalised")
            top = float(np.iinfo(dtype).max)
            return np.maximum(out.astype(np.float64) / top, -1.0)
        return out.astype(np.float64 if dtype.kind == "f" else dtype)  # a copy: the buffer's bytes are not kept

    def _sparse(self, out: np.ndarray, sparse, akey: str) -> None:
        """Apply a sparse accessor's substitutions to ``out`` in place."""
        n, skey = sparse.count, f"{akey}.sparse"
        if not _is_int(n) or not 1 <= n <= len(out):
            raise AssetError(f"{skey}.count: must be an integer in 1..{len(out)}, got {n!r}")
        parts = []
        for what, info, dtype, width in (("indices", sparse.indices, None, 1), ("values", sparse.values, out.dtype, out.shape[1])):
            if info is None:
                raise AssetError(f"{skey}.{what}: missing")
            if dtype is None:
                if info.componentType not in (5121, 5123, 5125):
                    raise AssetError(f"{skey}.indices.componentType: must be an unsigned integer type")
                dtype = _COMPONENTS[info.componentType]
            dtype = np.dtype(dtype).newbyteorder("<")
            data, start, length, _ = self.view(info.bufferView, f"{skey}.{what}.bufferView")
            offset = info.byteOffset or 0
            if offset + n * width * dtype.itemsize > length:
                raise AssetError(f"{skey}.{what}: {n} elements lie beyond bufferViews[{info.bufferView}]")
            parts.append(np.frombuffer(data, dtype, n * width, start + offset).reshape(n, width))
        idx = parts[0][:, 0].astype(np.int64)
        if idx.max() >= len(out):
            raise AssetError(f"{skey}.indices: index {int(idx.max())} out of range (the accessor has {len(out)} elements)")
        out[idx] = parts[1]

    # ------------------------------------------------------------ images and textures
    def image(self, i: int, key: str) -> np.ndarray:
        """Image ``i`` decoded (:func:`_png_pixels`, else Pillow): uint8 (H, W, 3) RGB or (H, W, 4) RGBA, row 0 the top row (no alpha: opaque)."""
        if i in self._pending:  # being decoded in a thread (decode_images)
            self._pending.pop(i).result()
        if i in self._images:
            return self._images[i]
        self._images[i] = self._decode(i, key)
        return self._images[i]

    def _decode(self, i: int, key: str) -> np.ndarray:
        """Image ``i`` read and decoded (``key``: the texture that uses it, for messages)."""
        import io

        from PIL import Image, UnidentifiedImageError

        img, ikey = self.g.images[i], f"images[{i}]"

        if img.bufferView is not None:
            data, start, length, _ = self.view(img.bufferView, f"{ikey}.bufferView")
            raw = data[start:start + length]
        elif isinstance(img.uri, str) and img.uri.startswith("data:"):
            raw = data_uri(img.uri, f"{ikey}.uri")
        elif isinstance(img.uri, str):
            file = self.path.parent / urllib.parse.unquote(img.uri)
            if not file.is_file():
                raise AssetError(f"{ikey}.uri: missing image file '{file}' (used by {key})")
            raw = file.read_bytes()
        else:
            raise AssetError(f"{ikey}: neither a uri nor a bufferView")
        try:
            with warnings.catch_warnings():  # Pillow's decompression-bomb and palette warnings
                warnings.simplefilter("ignore")
                with Image.open(io.BytesIO(raw)) as im:  # the header only: Pillow checks the chunks before the pixels
                    fast = _png_pixels(raw, im)
                    if fast is not None:
                        return fast
                    im.load()
                    if im.mode in ("I;16", "I;16B", "I", "F"):  # 16-bit greyscale: to 8 bits (glTF textures are 8-bit PNG/JPEG)
                        a = np.asarray(im, np.float64)
                        im = Image.fromarray(np.round(a / (65535.0 if a.max() > 255 else 255.0) * 255).astype(np.uint8))
                    rgba = np.array(im if im.mode in ("RGB", "RGBA") else im.convert("RGBA"), np.uint8)  # writable: Mitsuba takes no read-only array
        except UnidentifiedImageError:
            raise AssetError(f"{ikey}: not an image Pillow can decode (used by {key})")
        except (OSError, SyntaxError, ValueError) as e:
            raise AssetError(f"{ikey}: corrupt or truncated image ({_reason(e)}; used by {key})")
        return rgba

    def decode_images(self):
        """Start decoding every image the materials use, in threads; returns the pool (``shutdown`` waits for it).

        The decoders (libpng, Pillow's) release the GIL, so the images
        decode while the meshes are read. A problem with an image is left for
        :meth:`image` to report at its first use (which names the material
        that uses it).
        """
        from concurrent.futures import ThreadPoolExecutor

        used = set()
        for m in self.g.materials:
            infos = [getattr(m.pbrMetallicRoughness, n, None) for n in ("baseColorTexture", "metallicRoughnessTexture")]
            infos += [m.normalTexture, m.emissiveTexture]
            for info in infos:
                t = getattr(info, "index", None)
                if _is_int(t) and 0 <= t < len(self.g.textures) and _is_int(self.g.textures[t].source) \
                        and 0 <= self.g.textures[t].source < len(self.g.images):
                    used.add(self.g.textures[t].source)
        # a thread per image (up to twice the cores): three images on two cores then share both to the end, where a
        # thread per core would leave the third decoding alone on one
        pool = ThreadPoolExecutor(max_workers=max(1, min(len(used), 2 * (os.cpu_count() or 1))))

        def decode(i):
            try:
                self._images[i] = self._decode(i, "")
            except AssetError:
                pass

        for i in sorted(used):
            self._pending[i] = pool.submit(decode, i)
        return pool

    def texture(self, info, key: str) -> tuple[np.ndarray, dict]:
        """A textureInfo: (RGB or RGBA uint8 image, the :class:`Texture` fields of its sampler and transform)."""
        if not isinstance(info, dict):  # pygltflib keeps extension tables as dicts; textureInfo as objects
            info = {"index": info.index, "texCoord": info.texCoord, "extensions": info.extensions or {},
                    "scale": getattr(info, "scale", None), "strength": getattr(info, "strength", None)}
        t = self.g.textures[self.index(info.get("index"), "textures", f"{key}.index")]
        tkey = f"textures[{info['index']}]"
        source = t.source
        if source is None:
            raise AssetError(f"{tkey}.source: missing (an image in an extension we do not decode?)")
        rgba = self.image(self.index(source, "images", f"{tkey}.source"), key)
        fields = {"texcoord": info.get("texCoord") or 0, "source": f"{self.path.name}#images[{source}]"}
        if fields["texcoord"] not in (0, 1):
            raise AssetError(f"{key}.texCoord: only TEXCOORD_0 and TEXCOORD_1 are read, got {fields['texcoord']!r}")
        if t.sampler is not None:
            s = self.g.samplers[self.index(t.sampler, "samplers", f"{tkey}.sampler")]
            for name, value in (("wrapS", s.wrapS), ("wrapT", s.wrapT)):
                if value is not None and value not in _WRAP:
                    raise AssetError(f"samplers[{t.sampler}].{name}: {value!r} is not a glTF wrap mode")
            fields["wrap_u"], fields["wrap_v"] = _WRAP[s.wrapS or 10497], _WRAP[s.wrapT or 10497]
            fields["filter"] = "nearest" if s.magFilter == 9728 else "bilinear"
        transform = (info.get("extensions") or {}).get("KHR_texture_transform")
        if transform:
            xkey = f"{key}.extensions.KHR_texture_transform"
            offset = self.numbers(transform.get("offset"), 2, f"{xkey}.offset", [0.0, 0.0])
            rotation = self.number(transform.get("rotation"), f"{xkey}.rotation", 0.0)
            scale = self.numbers(transform.get("scale"), 2, f"{xkey}.scale", [1.0, 1.0])
            fields["uv_transform"] = texture_transform(offset, rotation, scale)
            if transform.get("texCoord") is not None:
                if transform["texCoord"] not in (0, 1):
                    raise AssetError(f"{xkey}.texCoord: only 0 and 1 are read, got {transform['texCoord']!r}")
                fields["texcoord"] = transform["texCoord"]
        return rgba, fields


#: glTF properties whose schema type is an integer (indices, counts, enums), wherever they appear
_INTEGER_KEYS = frozenset({"scene", "mesh", "camera", "skin", "buffer", "bufferView", "byteOffset", "byteLength", "byteStride",
                           "componentType", "count", "index", "source", "sampler", "material", "indices", "mode", "texCoord",
                           "magFilter", "minFilter", "wrapS", "wrapT", "POSITION", "NORMAL", "TANGENT", "TEXCOORD_0",
                           "TEXCOORD_1", "COLOR_0"})
#: glTF properties (below the top level: ``nodes`` there is the array of nodes) whose schema type is an array of integers
_INTEGER_ARRAYS = frozenset({"children", "nodes"})


def schema_types(doc, key: str = "") -> None:
    """Refuse the values whose JSON type breaks the glTF schema for the properties the reader uses.

    pygltflib converts a string where an integer belongs with ``int()`` (or
    keeps it), so a file with ``"mesh": "zero"`` would fail later without a
    place; this names the place: ``nodes[0].mesh: must be an integer``.
    """
    if isinstance(doc, dict):
        for k, v in doc.items():
            where = f"{key}.{k}" if key else str(k)
            if k == "extras":
                continue
            if k in _INTEGER_KEYS and not _is_int(v) and not (k == "indices" and key.endswith(".sparse")):  # a sparse accessor's is an object
                raise AssetError(f"{where}: must be an integer (the glTF schema), got {v!r}")
            if key and k in _INTEGER_ARRAYS and isinstance(v, list) and not all(_is_int(x) for x in v):
                raise AssetError(f"{where}: must be an array of integers (the glTF schema), got {v!r}")
            schema_types(v, where)
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            schema_types(v, f"{key}[{i}]")
    if not key and not isinstance(doc, dict):
        raise AssetError("not a glTF file (its JSON is not an object)")


def data_uri(uri: str, key: str) -> bytes:
    """The bytes of an RFC 2397 ``data:`` URI, base64 or (without ``;base64``) percent-encoded.

    pygltflib's own decoder takes only ``application/octet-stream`` URIs;
    images come as ``image/png`` and ``image/jpeg`` ones.
    """
    header, comma, payload = uri.partition(",")
    if not comma:
        raise AssetError(f"{key}: a data URI without a ',' before its data")
    if not header.endswith(";base64"):
        return urllib.parse.unquote_to_bytes(payload)
    try:
        return base64.b64decode(payload, validate=True)
    except (binascii.Error, ValueError):
        raise AssetError(f"{key}: a data URI whose data is not base64")


def texture_transform(offset, rotation: float, scale) -> np.ndarray:
    """KHR_texture_transform's matrix ``T * R * S`` (3, 3), applied to ``(u, v, 1)`` column vectors.

    As the extension's GLSL: ``R = [[cos r, -sin r], [sin r, cos r]]`` in the
    (u, v) plane (v down: counter-clockwise as the image is seen).
    """
    c, s = math.cos(rotation), math.sin(rotation)
    T = np.array([[1.0, 0.0, offset[0]], [0.0, 1.0, offset[1]], [0.0, 0.0, 1.0]])
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    S = np.diag([scale[0], scale[1], 1.0])
    return T @ R @ S


def _reason(e: BaseException) -> str:
    return str(e).splitlines()[0] if str(e) else type(e).__name__


def _png_pixels(raw: bytes, im) -> Optional[np.ndarray]:
    """The pixels of an 8-bit RGB or RGBA PNG decoded by libpng (imagecodecs), else ``None`` (Pillow decodes it).

    ``im`` is Pillow's image of ``raw`` opened but not loaded: its mode and
    raw mode say which files these are, so that every other kind (palette,
    grey, 16-bit, JPEG) keeps Pillow's conversions. libpng decodes the same
    texels as Pillow at about twice its speed, with the GIL released; a
    file it refuses is left to Pillow, whose message is the one reported.
    An RGB file's ``tRNS`` colour key becomes an alpha channel in libpng and
    is dropped, as Pillow's RGB mode drops it.
    """
    if im.format != "PNG" or im.mode not in ("RGB", "RGBA") or len(im.tile) != 1 or im.tile[0][3] != im.mode:  # [3]: the raw mode
        return None
    import imagecodecs

    try:
        pixels = imagecodecs.png_decode(raw)
    except imagecodecs.PngError:
        return None
    return np.ascontiguousarray(pixels[:, :, :3]) if im.mode == "RGB" and pixels.shape[2] == 4 else pixels


# ---------------------------------------------------------------- node tree
def local_matrix(r: _Reader, node, key: str) -> np.ndarray:
    """A node's local 4x4 matrix: ``matrix`` (column-major in the file) or ``T * R * S``."""
    if node.matrix is not None:
        m = r.numbers(node.matrix, 16, f"{key}.matrix", None).reshape(4, 4).T
        if not np.allclose(m[3], [0.0, 0.0, 0.0, 1.0]):
            raise AssetError(f"{key}.matrix: its last row is not (0, 0, 0, 1): not an affine transform")
        return m
    t = r.numbers(node.translation, 3, f"{key}.translation", [0.0, 0.0, 0.0])
    q = r.numbers(node.rotation, 4, f"{key}.rotation", [0.0, 0.0, 0.0, 1.0])
    s = r.numbers(node.scale, 3, f"{key}.scale", [1.0, 1.0, 1.0])
    norm = np.linalg.norm(q)
    if norm == 0:
        raise AssetError(f"{key}.rotation: a zero quaternion")
    x, y, z, w = q / norm
    rot = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                    [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                    [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    m = np.eye(4)
    m[:3, :3] = rot * s[None, :]
    m[:3, 3] = t
    return m


def scene_nodes(r: _Reader) -> list[tuple[int, np.ndarray]]:
    """(node index, node -> asset 4x4) of every node of the default scene, parents before children."""
    g = r.g
    if g.scene is not None:
        roots = g.scenes[r.index(g.scene, "scenes", "scene")].nodes or []
        rkey = f"scenes[{g.scene}].nodes"
    elif g.scenes:
        roots, rkey = g.scenes[0].nodes or [], "scenes[0].nodes"
    else:
        children = {c for n in g.nodes for c in (n.children or []) if _is_int(c)}
        roots, rkey = [i for i in range(len(g.nodes)) if i not in children], "nodes"
    if not isinstance(roots, list):
        raise AssetError(f"{rkey}: must be an array of node indices")
    out, seen = [], set()
    stack = [(r.index(n, "nodes", f"{rkey}[{k}]"), np.eye(4)) for k, n in reversed(list(enumerate(roots)))]
    while stack:
        i, parent = stack.pop()
        if i in seen:
            raise AssetError(f"nodes[{i}]: reached twice from the scene's roots (a cycle in the node tree, or a node with two parents)")
        seen.add(i)
        node, key = g.nodes[i], f"nodes[{i}]"
        world = parent @ local_matrix(r, node, key)
        out.append((i, world))
        children = node.children or []
        if not isinstance(children, list):
            raise AssetError(f"{key}.children: must be an array of node indices")
        for k in reversed(range(len(children))):
            stack.append((r.index(children[k], "nodes", f"{key}.children[{k}]"), world))
    return out


def node_names(r: _Reader) -> dict[int, str]:
    """Unique names of the nodes: their own (``node_<i>`` when unnamed), ``#<i>`` appended to repeats."""
    names, used = {}, {}
    for i, node in enumerate(r.g.nodes):
        base = node.name if isinstance(node.name, str) and node.name else f"node_{i}"
        base = base.replace("/", "_")
        used[base] = used.get(base, 0) + 1
        names[i] = base if used[base] == 1 else f"{base}#{i}"
    return names


# ---------------------------------------------------------------- primitives
def triangles(mode: int, idx: np.ndarray) -> np.ndarray:
    """Triangle list (M, 3) of a TRIANGLES, TRIANGLE_STRIP or TRIANGLE_FAN vertex sequence (the spec's orders)."""
    n = len(idx)
    if mode == 4:
        return idx[: n - n % 3].reshape(-1, 3)
    k = np.arange(max(n - 2, 0))
    if mode == 5:  # strip: (i, i+1, i+2) with every other triangle flipped to keep the winding
        even = k % 2 == 0
        return np.stack([idx[np.where(even, k, k + 1)], idx[np.where(even, k + 1, k)], idx[k + 2]], axis=1)
    return np.stack([idx[k + 1], idx[k + 2], np.full_like(idx[k], idx[0])], axis=1)  # fan: (i+1, i+2, 0)


def vertex_tangents(positions: np.ndarray, normals: np.ndarray, uv: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Per-vertex tangents (N, 4) from the UVs, in the manner of MikkTSpace (not its exact code).

    Each triangle's tangent and bitangent solve ``dP = T du + B dv`` over its
    edges (Lengyel's method), with glTF's texture coordinates turned to v-up
    ``(u, 1 - v)`` as MikkTSpace works in OpenGL's convention, so that ``B``
    points towards the top of the image; their directions are summed at the
    triangle's vertices weighted by the triangle's area (MikkTSpace weights
    by corner angle), made orthogonal to the vertex normal (Gram-Schmidt)
    and unit; ``w = sign(dot(cross(N, T), B))`` (+1 where it is 0). Unlike
    MikkTSpace, vertices are not split where the tangent frame is
    discontinuous (a UV seam within one vertex). A vertex with no usable UV
    gradient gets any unit tangent orthogonal to its normal.
    """
    f0, f1, f2 = faces[:, 0], faces[:, 1], faces[:, 2]
    e1, e2 = positions[f1] - positions[f0], positions[f2] - positions[f0]
    d1u, d2u = uv[f1, 0] - uv[f0, 0], uv[f2, 0] - uv[f0, 0]
    d1v, d2v = uv[f0, 1] - uv[f1, 1], uv[f0, 1] - uv[f2, 1]  # v up: (1 - v) differences
    det = d1u * d2v - d2u * d1v
    ok = np.abs(det) > 1e-20
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    T = (e1 * d2v[:, None] - e2 * d1v[:, None]) * inv[:, None]
    B = (e2 * d1u[:, None] - e1 * d2u[:, None]) * inv[:, None]
    cross = np.cross(e1, e2)
    area = np.sqrt(np.einsum("ij,ij->i", cross, cross))  # twice the area: the scale does not matter
    T *= (area / np.maximum(np.sqrt(np.einsum("ij,ij->i", T, T)), 1e-300))[:, None]
    B *= (area / np.maximum(np.sqrt(np.einsum("ij,ij->i", B, B)), 1e-300))[:, None]
    tan = np.empty_like(positions)
    bit = np.empty_like(positions)
    n = len(positions)
    for axis in range(3):  # bincount: a scatter-add many times faster than np.add.at
        tan[:, axis] = np.bincount(f0, T[:, axis], n) + np.bincount(f1, T[:, axis], n) + np.bincount(f2, T[:, axis], n)
        bit[:, axis] = np.bincount(f0, B[:, axis], n) + np.bincount(f1, B[:, axis], n) + np.bincount(f2, B[:, axis], n)
    tan -= normals * np.einsum("ij,ij->i", tan, normals)[:, None]
    length = np.linalg.norm(tan, axis=1)
    bad = length < 1e-12
    if bad.any():  # any direction orthogonal to the normal
        helper = np.where(np.abs(normals[bad, 0:1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
        fix = helper - normals[bad] * np.einsum("ij,ij->i", helper, normals[bad])[:, None]
        tan[bad] = fix
        length[bad] = np.linalg.norm(fix, axis=1)
    tan /= length[:, None]
    w = np.where(np.einsum("ij,ij->i", np.cross(normals, tan), bit) < 0, -1.0, 1.0)
    return np.concatenate([tan, w[:, None]], axis=1)


def _primitive(r: _Reader, prim, key: str, world: np.ndarray, needs_tangents) -> Optional[dict]:
    """A triangle primitive's arrays in the asset frame (``None`` for points and lines).

    Tangents to be generated come as the function that generates them
    (:class:`MeshPart` calls it when they are first read).
    """
    mode = 4 if prim.mode is None else prim.mode
    if mode not in range(7):
        raise AssetError(f"{key}.mode: {mode!r} is not a glTF primitive mode")
    if mode not in _TRIANGLE_MODES:
        return None
    attrs = prim.attributes
    if attrs is None or getattr(attrs, "POSITION", None) is None:
        raise AssetError(f"{key}.attributes.POSITION: missing")
    pos = r.accessor(attrs.POSITION, f"{key}.attributes.POSITION")
    if pos.shape[1] != 3:
        raise AssetError(f"{key}.attributes.POSITION: must be VEC3")
    pos = pos.astype(np.float64, copy=False)  # integer positions: KHR_mesh_quantization
    if not np.isfinite(pos).all():
        bad = int(np.argmax(~np.isfinite(pos).all(axis=1)))
        raise AssetError(f"{key}.attributes.POSITION: vertex {bad} is not finite ({pos[bad].tolist()})")
    n = len(pos)
    if prim.indices is not None:
        idx = r.accessor(prim.indices, f"{key}.indices")
        if idx.shape[1] != 1 or idx.dtype.kind not in "u":
            raise AssetError(f"{key}.indices: must be SCALAR unsigned integers")
        idx = idx[:, 0].astype(np.int64)
        if idx.size and idx.max() >= n:
            raise AssetError(f"{key}.indices: index {int(idx.max())} out of range (POSITION has {n} vertices)")
    else:
        idx = np.arange(n, dtype=np.int64)
    faces = triangles(mode, idx)

    def attribute(name: str, widths, what: str) -> Optional[np.ndarray]:
        value = getattr(attrs, name, None)
        if value is None:
            return None
        a = r.accessor(value, f"{key}.attributes.{name}")
        if a.shape[1] not in widths or len(a) != n:
            raise AssetError(f"{key}.attributes.{name}: must be {what} with one per vertex ({n})")
        a = a.astype(np.float64, copy=False)
        if not np.isfinite(a).all():
            raise AssetError(f"{key}.attributes.{name}: values that are not finite")
        return a

    normals = attribute("NORMAL", (3,), "VEC3")
    tangents = attribute("TANGENT", (4,), "VEC4")
    uv0 = attribute("TEXCOORD_0", (2,), "VEC2")
    uv1 = attribute("TEXCOORD_1", (2,), "VEC2")
    colors = attribute("COLOR_0", (3, 4), "VEC3 or VEC4")
    linear, shift = world[:3, :3], world[:3, 3]
    det = float(np.linalg.det(linear))
    if det == 0.0 or not math.isfinite(det):
        raise AssetError(f"{key}: its node's matrix is singular (a zero scale): the mesh has no extent")
    identity = np.array_equal(world, np.eye(4))  # a file's usual single root node: nothing to transform
    positions = pos if identity else pos @ linear.T + shift
    if det < 0:  # a mirror: keep the triangles counter-clockwise from the front
        faces = faces[:, [0, 2, 1]]
    if normals is not None and not identity:
        normals = normals @ np.linalg.inv(linear)  # inverse transpose, for row vectors
        normals /= np.maximum(np.sqrt(np.einsum("ij,ij->i", normals, normals))[:, None], 1e-300)
    uv_set = needs_tangents(prim.material)
    if tangents is not None:
        t = tangents[:, :3].copy() if identity else tangents[:, :3] @ linear.T
        t /= np.maximum(np.linalg.norm(t, axis=1, keepdims=True), 1e-300)
        tangents = np.concatenate([t, np.sign(det) * np.where(tangents[:, 3:] < 0, -1.0, 1.0)], axis=1)
    elif uv_set is not None:
        uv = uv0 if uv_set == 0 else uv1
        if uv is None:
            raise AssetError(f"{key}.attributes.TEXCOORD_{uv_set}: missing, but the material's normal map reads it")
        if normals is None:  # flat shading: one vertex per triangle corner, the face's normal
            positions, uv0, uv1, colors = (None if a is None else a[faces.ravel()] for a in (positions, uv0, uv1, colors))
            faces = np.arange(len(positions)).reshape(-1, 3)
            e = np.cross(positions[faces[:, 1]] - positions[faces[:, 0]], positions[faces[:, 2]] - positions[faces[:, 0]])
            e /= np.maximum(np.linalg.norm(e, axis=1, keepdims=True), 1e-300)
            normals = np.repeat(e, 3, axis=0)
            uv = uv0 if uv_set == 0 else uv1
        tangents = functools.partial(vertex_tangents, positions, normals, uv, faces)
    return {"positions": positions, "faces": faces, "normals": normals, "uv0": uv0, "uv1": uv1,
            "tangents": tangents, "colors": None if colors is None else colors[:, :3]}


# ---------------------------------------------------------------- materials
def _ext(obj) -> dict:
    e = getattr(obj, "extensions", None)
    return e if isinstance(e, dict) else {}


def _scaled(data: np.ndarray, factor, encoding: str, fields: dict) -> Texture:
    """A texture of ``data`` (uint8, ``encoding``) times ``factor`` (per channel): kept as uint8 when the factor is 1."""
    factor = np.asarray(factor, np.float64).reshape(-1)
    if np.all(factor == 1.0):
        return Texture(np.ascontiguousarray(data), encoding, **fields)
    values = data.astype(np.float64) / 255.0
    if encoding == "srgb":
        values = srgb_to_linear(values)
    return Texture(np.ascontiguousarray((values * factor).astype(np.float32)), "linear", **fields)


def _channel(rgba: np.ndarray, c: int) -> np.ndarray:
    return rgba[:, :, c:c + 1]


class _Materials:
    """glTF materials mapped onto :class:`PrincipledMaterial`, made once each (textures shared)."""

    def __init__(self, r: _Reader):
        self.r = r
        self.made: dict = {}

    def normal_uv(self, index) -> Optional[int]:
        """The UV set a material's normal map reads (``None``: it has none)."""
        if index is None:
            return None
        mat = self.r.g.materials[self.r.index(index, "materials", "material")]
        nt = mat.normalTexture
        if nt is None:
            return None
        ext = (nt.extensions or {}).get("KHR_texture_transform") or {}
        return ext.get("texCoord", nt.texCoord or 0)

    def get(self, index) -> PrincipledMaterial:
        if index not in self.made:
            self.made[index] = self._make(index)
        return self.made[index]

    def _make(self, index) -> PrincipledMaterial:
        r = self.r
        if index is None:  # the spec's default material: every property at its default
            return PrincipledMaterial(name="default", base_color=(1.0, 1.0, 1.0), roughness=1.0, metallic=1.0)
        mat, key = r.g.materials[index], f"materials[{index}]"
        pbr = mat.pbrMetallicRoughness
        pkey = f"{key}.pbrMetallicRoughness"
        out = PrincipledMaterial(name=mat.name if isinstance(mat.name, str) else f"material_{index}")
        base = r.numbers(getattr(pbr, "baseColorFactor", None), 4, f"{pkey}.baseColorFactor", [1.0, 1.0, 1.0, 1.0])
        metal = r.number(getattr(pbr, "metallicFactor", None), f"{pkey}.metallicFactor", 1.0, 0.0, 1.0)
        rough = r.number(getattr(pbr, "roughnessFactor", None), f"{pkey}.roughnessFactor", 1.0, 0.0, 1.0)
        alpha_tex = None
        if pbr is not None and pbr.baseColorTexture is not None:
            rgba, fields = r.texture(pbr.baseColorTexture, f"{pkey}.baseColorTexture")
            out.base_color = _scaled(rgba[:, :, :3], base[:3], "srgb", fields)
            alpha_tex = (rgba, fields)
        else:
            out.base_color = tuple(float(c) for c in base[:3])
        if pbr is not None and pbr.metallicRoughnessTexture is not None:
            rgba, fields = r.texture(pbr.metallicRoughnessTexture, f"{pkey}.metallicRoughnessTexture")
            out.roughness = _scaled(_channel(rgba, 1), rough, "linear", fields)
            out.metallic = _scaled(_channel(rgba, 2), metal, "linear", fields)
        else:
            out.roughness, out.metallic = rough, metal
        self._alpha(out, mat, key, base[3], alpha_tex)
        if mat.normalTexture is not None:
            rgba, fields = r.texture(mat.normalTexture, f"{key}.normalTexture")
            out.normal_map = Texture(np.ascontiguousarray(rgba[:, :, :3]), "linear", **fields)
            out.normal_scale = r.number(mat.normalTexture.scale, f"{key}.normalTexture.scale", 1.0)
        self._emission(out, mat, key)
        out.double_sided = bool(mat.doubleSided)
        self._extensions(out, mat, key)
        return out

    def _alpha(self, out, mat, key, factor: float, alpha_tex) -> None:
        """OPAQUE: 1; MASK: ``alpha >= alphaCutoff`` baked to 0 or 1; BLEND: alpha as opacity."""
        mode = mat.alphaMode or "OPAQUE"
        if mode not in ("OPAQUE", "MASK", "BLEND"):
            raise AssetError(f"{key}.alphaMode: {mode!r} is not OPAQUE, MASK or BLEND")
        if mode == "OPAQUE":
            return
        if alpha_tex is None:
            alpha = factor
        else:  # an image without alpha is opaque
            rgba = alpha_tex[0]
            texels = rgba[:, :, 3:4] if rgba.shape[2] == 4 else np.full(rgba.shape[:2] + (1,), 255, np.uint8)
            alpha = texels.astype(np.float64) / 255.0 * factor
        if mode == "MASK":
            cutoff = self.r.number(mat.alphaCutoff, f"{key}.alphaCutoff", 0.5, 0.0)
            alpha = np.where(np.asarray(alpha) >= cutoff, 1.0, 0.0)
        if alpha_tex is None or np.all(alpha == 1.0):
            out.opacity = float(np.min(alpha))
        else:
            out.opacity = Texture(np.ascontiguousarray(np.asarray(alpha, np.float32)), "linear", **alpha_tex[1])

    def _emission(self, out, mat, key) -> None:
        """The emission: emissiveFactor x emissiveTexture (sRGB) x KHR_materials_emissive_strength, as radiance (W m^-2 sr^-1)."""
        r = self.r
        factor = r.numbers(mat.emissiveFactor, 3, f"{key}.emissiveFactor", [0.0, 0.0, 0.0])
        strength = _ext(mat).get("KHR_materials_emissive_strength", {}).get("emissiveStrength")
        factor = factor * r.number(strength, f"{key}.extensions.KHR_materials_emissive_strength.emissiveStrength", 1.0, 0.0)
        if not factor.any():
            return
        if mat.emissiveTexture is not None:
            rgba, fields = r.texture(mat.emissiveTexture, f"{key}.emissiveTexture")
            out.emission = _scaled(rgba[:, :, :3], factor, "srgb", fields)
        else:
            out.emission = tuple(float(c) for c in factor)

    def _factor_texture(self, table: dict, name: str, tex_name: str, channel: int, key: str, invert: bool = False):
        """A factor (default 0) times a texture's channel; ``1 - that`` when ``invert`` (a roughness to a gloss)."""
        r = self.r
        factor = r.number(table.get(name), f"{key}.{name}", 0.0, 0.0, 1.0)
        info = table.get(tex_name)
        if info is None:
            return 1.0 - factor if invert else factor
        rgba, fields = r.texture(info, f"{key}.{tex_name}")
        values = _channel(rgba, channel).astype(np.float64) / 255.0 * factor
        return Texture(np.ascontiguousarray((1.0 - values if invert else values).astype(np.float32)), "linear", **fields)

    def _extensions(self, out, mat, key) -> None:
        """KHR_materials_transmission, _ior, _clearcoat, _sheen, _specular onto the principled parameters.

        transmissionFactor x R -> ``spec_trans``; clearcoatFactor x R ->
        ``clearcoat``, 1 - clearcoatRoughnessFactor x G -> ``clearcoat_gloss``;
        sheen: the largest channel of sheenColorFactor -> ``sheen`` (Mitsuba's
        sheen is a weight, its colour follows the base colour with
        ``sheen_tint``; sheen textures and roughness are not read); ior and
        specular: ``eta = ior`` when specularFactor is 1, else ``specular`` =
        F0 / 0.08 with F0 = ((ior - 1) / (ior + 1))^2 x specularFactor
        (Mitsuba's principled has F0 = 0.08 specular; specular textures and
        specularColorFactor are not read).
        """
        ext, r = _ext(mat), self.r
        xkey = f"{key}.extensions"
        if "KHR_materials_transmission" in ext:
            out.spec_trans = self._factor_texture(ext["KHR_materials_transmission"], "transmissionFactor", "transmissionTexture", 0,
                                                  f"{xkey}.KHR_materials_transmission")
        if "KHR_materials_clearcoat" in ext:
            cc, ckey = ext["KHR_materials_clearcoat"], f"{xkey}.KHR_materials_clearcoat"
            out.clearcoat = self._factor_texture(cc, "clearcoatFactor", "clearcoatTexture", 0, ckey)
            out.clearcoat_gloss = self._factor_texture(cc, "clearcoatRoughnessFactor", "clearcoatRoughnessTexture", 1, ckey, invert=True)
        if "KHR_materials_sheen" in ext:
            color = r.numbers(ext["KHR_materials_sheen"].get("sheenColorFactor"), 3, f"{xkey}.KHR_materials_sheen.sheenColorFactor", [0.0] * 3)
            out.sheen = float(np.clip(color.max(), 0.0, 1.0))
        if "KHR_materials_ior" in ext or "KHR_materials_specular" in ext:
            ior = r.number(ext.get("KHR_materials_ior", {}).get("ior"), f"{xkey}.KHR_materials_ior.ior", 1.5, 1.0)
            spec = r.number(ext.get("KHR_materials_specular", {}).get("specularFactor"),
                            f"{xkey}.KHR_materials_specular.specularFactor", 1.0, 0.0, 1.0)
            if spec == 1.0 and ior > 1.0:
                out.eta = ior
            else:
                out.specular = float(np.clip(((ior - 1.0) / (ior + 1.0)) ** 2 * spec / 0.08, 0.0, 1.0))


# ---------------------------------------------------------------- the file
def read_gltf(path: str | Path, units: str = "m") -> Asset:
    """Read a ``.glb`` or ``.gltf`` file into an :class:`Asset` (see the module's notes).

    Parameters
    ----------
    path : str or pathlib.Path
    units : {"m"}
        glTF is metres by its specification; anything else is refused.

    Raises
    ------
    AssetError
        One line: what is wrong and where in the file.
    """
    path = Path(path)
    if units != "m":
        raise AssetError(f"units: a glTF file is in metres by its specification (units = \"m\"), not {units!r}")
    r = _Reader(path)
    pool = r.decode_images()
    try:
        return _read(r, path)
    finally:
        pool.shutdown()


def _read(r: _Reader, path: Path) -> Asset:
    materials = _Materials(r)
    names = node_names(r)
    parts, used = [], {}
    skipped = 0
    nodes = scene_nodes(r)
    for i, world in nodes:
        node = r.g.nodes[i]
        if node.mesh is None:
            continue
        m = r.index(node.mesh, "meshes", f"nodes[{i}].mesh")
        prims = r.g.meshes[m].primitives or []
        if not isinstance(prims, list):
            raise AssetError(f"meshes[{m}].primitives: must be an array")
        for k, prim in enumerate(prims):
            pkey = f"meshes[{m}].primitives[{k}]"
            mat = prim.material
            if mat is not None:
                r.index(mat, "materials", f"{pkey}.material")
            arrays = _primitive(r, prim, pkey, world, materials.normal_uv)
            if arrays is None:
                skipped += 1
                continue
            if mat not in used:
                used[mat] = len(used)
            parts.append(MeshPart(name=names[i] if len(prims) == 1 else f"{names[i]}.{k}", node=names[i],
                                  node_to_asset=world, material=used[mat], **arrays))
    if not parts:
        raise AssetError("no triangles: the default scene has no triangle primitives"
                         + (f" ({skipped} points or lines primitives skipped)" if skipped else ""))
    asset = Asset(file=path, sha256="", units="m", parts=parts, materials=[materials.get(m) for m in used])  # images decoded meanwhile
    _check_extent(asset)
    asset.lights = punctual_lights(r, nodes)
    return asset


def _check_extent(asset: Asset) -> None:
    """Refuse an asset whose triangles all have zero area (every vertex on one point or one line)."""
    for part in asset.parts:
        for faces in (part.faces[:4096], part.faces):  # a few triangles first: nearly always enough
            p = part.positions[faces]
            if np.abs(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])).max(initial=0.0) > 0:
                return
    lo, hi = asset.bounds()
    raise AssetError(f"zero extent: every triangle has zero area (bounds {lo.tolist()} .. {hi.tolist()} m)")



#: luminous efficacy (lm/W) of 555 nm light, the photometric -> radiometric factor for KHR_lights_punctual
LUMENS_PER_WATT = 683.0


def punctual_lights(r: _Reader, nodes) -> list[dict]:
    """KHR_lights_punctual lights of the default scene's nodes as scene-format light tables (asset frame).

    A light sits at its node's origin and shines along the node's -z axis.
    glTF gives point and spot intensity in candela (lm/sr) and directional
    illuminance in lux (lm/m^2); they become W/sr and W/m^2 by dividing by
    683 lm/W (the luminous efficacy at 555 nm, as Blender's glTF importer
    does), times the light's linear ``color``. A spot's ``outerConeAngle``
    is the ``cutoff_deg``, its ``innerConeAngle`` the ``beam_width_deg``
    (Mitsuba's spot falls off linearly in angle between them, glTF's
    smoothly: an approximation); ``range`` is ignored (no light reaches
    only so far in a physically based renderer).
    """
    table = (_ext(r.g).get("KHR_lights_punctual") or {}).get("lights") or []
    out = []
    for i, world in nodes:
        ref = _ext(r.g.nodes[i]).get("KHR_lights_punctual")
        if not ref:
            continue
        key = f"nodes[{i}].extensions.KHR_lights_punctual.light"
        k = ref.get("light")
        if not _is_int(k) or not 0 <= k < len(table) or not isinstance(table[k], dict):
            raise AssetError(f"{key}: must be an index into extensions.KHR_lights_punctual.lights ({len(table)} lights), got {k!r}")
        light, lkey = table[k], f"extensions.KHR_lights_punctual.lights[{k}]"
        color = r.numbers(light.get("color"), 3, f"{lkey}.color", [1.0, 1.0, 1.0])
        power = (color * r.number(light.get("intensity"), f"{lkey}.intensity", 1.0, 0.0) / LUMENS_PER_WATT).tolist()
        position = world[:3, 3].tolist()
        direction = -world[:3, 2]
        if not np.linalg.norm(direction) > 0:
            raise AssetError(f"nodes[{i}]: a light node whose matrix has no -z axis (a zero scale)")
        direction = (direction / np.linalg.norm(direction)).tolist()
        kind = light.get("type")
        if kind == "point":
            out.append({"type": "point", "position": position, "intensity": power})
        elif kind == "directional":
            out.append({"type": "directional", "direction": direction, "irradiance": power})
        elif kind == "spot":
            spot = light.get("spot") or {}
            outer = r.number(spot.get("outerConeAngle"), f"{lkey}.spot.outerConeAngle", math.pi / 4, 0.0, math.pi / 2)
            inner = r.number(spot.get("innerConeAngle"), f"{lkey}.spot.innerConeAngle", 0.0, 0.0, outer)
            if outer == 0.0:
                raise AssetError(f"{lkey}.spot.outerConeAngle: a spot with no cone")
            out.append({"type": "spot", "position": position, "look_at": (np.asarray(position) + direction).tolist(), "intensity": power,
                        "cutoff_deg": math.degrees(outer), "beam_width_deg": max(math.degrees(inner), 1e-3)})
        else:
            raise AssetError(f"{lkey}.type: {kind!r} is not point, spot or directional")
    return out
