"""Write small glTF files for tests with pygltflib (the writer is the library's, not ours)."""

from __future__ import annotations

import base64
import io
from pathlib import Path

import numpy as np
import pygltflib as pg

_TYPES = {1: "SCALAR", 2: "VEC2", 3: "VEC3", 4: "VEC4"}
_COMPONENTS = {np.dtype(np.float32): pg.FLOAT, np.dtype(np.uint32): pg.UNSIGNED_INT, np.dtype(np.uint16): pg.UNSIGNED_SHORT,
               np.dtype(np.uint8): pg.UNSIGNED_BYTE, np.dtype(np.int16): pg.SHORT, np.dtype(np.int8): pg.BYTE}


def png_bytes(rgb: np.ndarray) -> bytes:
    """An (H, W, 3 or 4) uint8 array as PNG bytes (Pillow)."""
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.asarray(rgb, np.uint8)).save(buf, format="PNG")
    return buf.getvalue()


class Builder:
    """A glTF document and its one binary buffer, grown by ``add_*`` calls."""

    def __init__(self):
        self.g = pg.GLTF2(asset=pg.Asset(version="2.0"), scene=0, scenes=[pg.Scene(nodes=[])])
        self.blob = bytearray()

    def _view(self, data: bytes, target=None) -> int:
        while len(self.blob) % 4:
            self.blob.append(0)
        self.g.bufferViews.append(pg.BufferView(buffer=0, byteOffset=len(self.blob), byteLength=len(data), target=target))
        self.blob += data
        return len(self.g.bufferViews) - 1

    def accessor(self, array, normalized: bool = False, indices: bool = False) -> int:
        a = np.ascontiguousarray(array)
        width = 1 if a.ndim == 1 else a.shape[1]
        view = self._view(a.tobytes(), pg.ELEMENT_ARRAY_BUFFER if indices else pg.ARRAY_BUFFER)
        acc = pg.Accessor(bufferView=view, componentType=_COMPONENTS[a.dtype], count=len(a), type=_TYPES[width],
                          normalized=normalized or None)
        if a.dtype == np.float32 and not indices and np.isfinite(a).all():
            acc.min = a.reshape(len(a), -1).min(axis=0).tolist()
            acc.max = a.reshape(len(a), -1).max(axis=0).tolist()
        self.g.accessors.append(acc)
        return len(self.g.accessors) - 1

    def mesh(self, positions, faces=None, material=None, mode=pg.TRIANGLES, **attributes) -> int:
        """A one-primitive mesh; ``attributes`` are glTF attribute names -> arrays (already the right dtype)."""
        attrs = pg.Attributes(POSITION=self.accessor(np.asarray(positions, np.float32)))
        for name, value in attributes.items():
            normalized = np.asarray(value).dtype != np.float32
            setattr(attrs, name, self.accessor(np.asarray(value), normalized=normalized))
        prim = pg.Primitive(attributes=attrs, mode=mode, material=material,
                            indices=None if faces is None else self.accessor(np.asarray(faces, np.uint32).ravel(), indices=True))
        self.g.meshes.append(pg.Mesh(primitives=[prim]))
        return len(self.g.meshes) - 1

    def node(self, parent=None, **fields) -> int:
        self.g.nodes.append(pg.Node(**fields))
        i = len(self.g.nodes) - 1
        if parent is None:
            self.g.scenes[0].nodes.append(i)
        else:
            self.g.nodes[parent].children.append(i)
        return i

    def image(self, rgb: np.ndarray, sampler: dict | None = None) -> int:
        """A PNG image in the buffer and a texture reading it; returns the texture index."""
        self.g.images.append(pg.Image(bufferView=self._view(png_bytes(rgb)), mimeType="image/png"))
        s = None
        if sampler is not None:
            self.g.samplers.append(pg.Sampler(**sampler))
            s = len(self.g.samplers) - 1
        self.g.textures.append(pg.Texture(source=len(self.g.images) - 1, sampler=s))
        return len(self.g.textures) - 1

    def material(self, **fields) -> int:
        self.g.materials.append(pg.Material(**fields))
        return len(self.g.materials) - 1

    def save(self, path: Path, buffer: str = "glb") -> Path:
        """Write ``path``: ``buffer`` "glb" (a .glb), "external" (.gltf + .bin) or "datauri" (.gltf)."""
        path = Path(path)
        data = bytes(self.blob)
        if buffer == "glb":
            self.g.buffers = [pg.Buffer(byteLength=len(data))]
            self.g.set_binary_blob(data)
            self.g.save_binary(str(path))
        elif buffer == "external":
            bin_name = path.with_suffix(".bin").name
            path.with_suffix(".bin").write_bytes(data)
            self.g.buffers = [pg.Buffer(byteLength=len(data), uri=bin_name)]
            self.g.save_json(str(path))
        else:
            uri = "data:application/octet-stream;base64," + base64.b64encode(data).decode()
            self.g.buffers = [pg.Buffer(byteLength=len(data), uri=uri)]
            self.g.save_json(str(path))
        return path


def quad(size: float = 1.0):
    """A unit quad in the xy plane facing +z: positions (4, 3), faces (2, 3), uv (4, 2) (glTF: v down, (0, 0) top left)."""
    h = size / 2
    positions = np.array([[-h, -h, 0], [h, -h, 0], [h, h, 0], [-h, h, 0]], np.float32)
    faces = np.array([[0, 1, 2], [0, 2, 3]], np.uint32)
    uv = np.array([[0, 1], [1, 1], [1, 0], [0, 0]], np.float32)
    return positions, faces, uv


def box():
    """A unit cube centred at the origin, 12 triangles counter-clockwise from outside: positions (8, 3), faces (12, 3)."""
    import trimesh

    m = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    return np.asarray(m.vertices, np.float32), np.asarray(m.faces, np.uint32)
