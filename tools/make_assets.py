"""Build the shipped asset set (assets/*.glb, assets/hdri/*.exr, assets/LICENSES.md) from registry packages.

Every file under ``assets/`` is made here from three packages of the public
registries, at pinned versions, so that anyone can check and rebuild them:

* PyPI ``pybullet`` 3.2.7: its ``pybullet_data`` folder (meshes, textures,
  URDF scales and colours; Bullet's zlib licence or the BSD-style licence
  of the table, Erwin Coumans and contributors);
* PyPI ``scikit-image`` 0.26.0: ``skimage.data.gravel()`` (CC0), the base
  colour and, through its luminance as a height field, the normal map of the
  gravel slab;
* npm ``@pmndrs/assets`` 1.7.0: three of its CC0 Poly Haven HDRIs
  (``hdri/<name>.exr.js``, base64 EXR files, 512 x 256), fetched with
  ``npm pack`` and checked against the registry's sha512.

Conventions of every written ``.glb`` (docs/assets.md): glTF's +y up,
metres, right-handed; the object's real size; its lowest point at y = 0 and
its bounding box centred on x = z = 0, so that an asset placed at a table
top's height stands on it. URDF meshes are z-up: they are turned by
(x, y, z) -> (x, z, -y), a proper rotation. Textures are embedded as the
package ships their bytes (PNG or JPEG), except where a change is listed in
``assets/LICENSES.md``.

Run (a build-time tool: ``pip install '.[assets]'`` brings its packages)::

    python tools/make_assets.py            # rewrites assets/
    python tools/make_assets.py --check    # rebuilds in memory, fails if assets/ differs
"""

from __future__ import annotations

import argparse
import base64
import hashlib
import importlib.metadata
import io
import json
import re
import subprocess
import sys
import tarfile
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pygltflib
import trimesh
from PIL import Image

ROOT = Path(__file__).resolve().parents[1]
ASSETS = ROOT / "assets"

PYBULLET_VERSION = "3.2.7"
SKIMAGE_VERSION = "0.26.0"
PMNDRS = "@pmndrs/assets@1.7.0"
# the registry's dist.integrity of @pmndrs/assets 1.7.0 (`npm view @pmndrs/assets@1.7.0 dist.integrity`)
PMNDRS_SHA512 = "zHmKNS+3Jvu9K3zJBQfYQKT9Pn9IQt8s0q/eJC3CXKpWpyg6IBa+ivN9NgDn+fDT2AVjUh2YRZ//GXUueuAdCg=="
# the three whose DWAB/resize ringing left the least negative energy (< 0.005 % of the total; sky, park, ... lose 5-12 %)
HDRIS = ("apartment", "city", "venice")

# URDF (z up) -> glTF (y up): (x, y, z) -> (x, z, -y); det = +1, so windings stay counter-clockwise
Z_UP_TO_Y_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])

ZLIB = "zlib (Bullet; pybullet's LICENSE.txt)"
BULLET_BSD = "BSD-2-Clause-style (pybullet_data table/: Copyright (c) 2017 Erwin Coumans, Google Inc.; bullet3 data/table/license.txt)"


@dataclass
class Part:
    """One triangle list of an asset, in the asset frame (metres, +y up), with its material."""

    positions: np.ndarray  # (N, 3)
    normals: np.ndarray  # (N, 3), unit
    faces: np.ndarray  # (M, 3), counter-clockwise seen from outside
    material: dict  # a glTF material (pygltflib keyword arguments) + "texture": image bytes or None
    uvs: np.ndarray | None = None  # (N, 2), glTF convention: (0, 0) top-left
    tangents: np.ndarray | None = None  # (N, 4), for a normal map


@dataclass
class Built:
    """One finished asset: its parts and its licence row."""

    name: str
    parts: list[Part]
    source: str
    author: str
    licence: str
    changes: str
    images: dict = field(default_factory=dict)  # name -> (bytes, mime), filled by the writer


# ---------------------------------------------------------------- sources


def pybullet_data_dir() -> Path:
    """The installed ``pybullet_data`` folder, refused unless it is pybullet 3.2.7's."""
    version = importlib.metadata.version("pybullet")
    if version != PYBULLET_VERSION:
        sys.exit(f"tools/make_assets.py: pybullet {version} installed, the asset set is built from {PYBULLET_VERSION}")
    import pybullet_data

    return Path(pybullet_data.getDataPath())


def pmndrs_package(workdir: Path) -> Path:
    """``npm pack`` @pmndrs/assets at the pinned version into ``workdir`` and unpack it; returns its ``package/`` folder."""
    subprocess.run(["npm", "pack", "--silent", PMNDRS], cwd=workdir, check=True, capture_output=True)
    (tgz,) = workdir.glob("pmndrs-assets-*.tgz")
    digest = base64.b64encode(hashlib.sha512(tgz.read_bytes()).digest()).decode()
    if digest != PMNDRS_SHA512:
        sys.exit(f"tools/make_assets.py: {tgz.name}: sha512 {digest} is not the registry's {PMNDRS_SHA512}")
    with tarfile.open(tgz) as tar:
        tar.extractall(workdir, filter="data")
    return workdir / "package"


def data_uri_bytes(js_file: Path) -> bytes:
    """The bytes of the base64 data URI that an @pmndrs/assets module exports."""
    match = re.search(r"base64,([A-Za-z0-9+/=]+)", js_file.read_text())
    return base64.b64decode(match.group(1))


def mtl_texture(obj_file: Path) -> Path | None:
    """The ``map_Kd`` file of an OBJ's material library (relative to the .mtl), or None."""
    text = obj_file.read_text(errors="replace")
    lib = re.search(r"^mtllib\s+(\S+)", text, re.M)
    if not lib:
        return None
    mtl = obj_file.parent / lib.group(1)
    found = re.search(r"^\s*map_Kd\s+(\S+)", mtl.read_text(errors="replace"), re.M)
    return (mtl.parent / found.group(1)) if found else None


# ---------------------------------------------------------------- geometry


def obj_parts(obj_file: Path, scale, rotation: np.ndarray, material: dict, texture: bytes | None = None) -> list[Part]:
    """The meshes of an OBJ (read by trimesh), scaled (in the file's own axes) then rotated into the asset frame.

    Normals come from the file when it has them (transformed by the inverse
    transpose of the scale), else from trimesh's smooth shading with its
    default crease angle; texture coordinates have v flipped to glTF's.
    """
    scene = trimesh.load(obj_file, process=False, force="scene")
    file_normals = re.search(r"^vn\s", obj_file.read_text(errors="replace"), re.M) is not None
    scale = np.broadcast_to(np.asarray(scale, dtype=float), (3,))
    parts = []
    for mesh in scene.dump():
        has_uv = texture is not None and getattr(mesh.visual, "uv", None) is not None
        if not file_normals and not has_uv:
            mesh = mesh.smooth_shaded  # hard edges split, smooth ones shared: no normals in the file
        positions = (np.asarray(mesh.vertices) * scale) @ rotation.T
        normals = (np.asarray(mesh.vertex_normals) / scale) @ rotation.T
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        faces = np.asarray(mesh.faces, dtype=np.int64)
        if np.prod(np.sign(scale)) < 0:
            faces = faces[:, ::-1]
        uvs = None
        if has_uv:
            uv = np.asarray(mesh.visual.uv, dtype=float)
            uvs = np.column_stack([uv[:, 0], 1.0 - uv[:, 1]])
        parts.append(Part(positions, normals, faces, dict(material, texture=texture if has_uv else None), uvs))
    return parts


def box_part(size, centre, material: dict, texture: bytes | None, images_per_m: float) -> Part:
    """An axis-aligned box (asset frame): 24 vertices with face normals, uv and tangents per face.

    Each face's uv are its size in metres times ``images_per_m``, so the
    texture has one scale on every face; the tangent is +u (glTF's w = +1:
    normal x tangent points to the top of the image).
    """
    size = np.asarray(size, float)
    half = size / 2
    centre = np.asarray(centre, float)
    positions, normals, uvs, tangents, faces = [], [], [], [], []
    for axis in range(3):
        ia, ib = (axis + 1) % 3, (axis + 2) % 3
        for sign in (1.0, -1.0):
            n = np.zeros(3)
            n[axis] = sign
            a = np.zeros(3)
            a[ia] = 1.0
            b = np.cross(n, a)  # a x b = n: corners in (a, b) order run counter-clockwise seen from outside
            base = len(positions)
            for su, sv in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                positions.append(centre + n * half[axis] + su * a * half[ia] + sv * b * half[ib])
                normals.append(n)
                # u grows along a; the top of the image (v = 0) is at +b
                uvs.append(((su + 1) / 2 * size[ia] * images_per_m, (1 - sv) / 2 * size[ib] * images_per_m))
                tangents.append((*a, 1.0))
            faces += [(base, base + 1, base + 2), (base, base + 2, base + 3)]
    return Part(np.array(positions), np.array(normals), np.array(faces, dtype=np.int64), dict(material, texture=texture), np.array(uvs), np.array(tangents))


def merged(parts: list[Part]) -> Part:
    """One part of several that share a material (the first one's)."""
    offsets = np.cumsum([0] + [len(p.positions) for p in parts[:-1]])
    uvs = np.vstack([p.uvs for p in parts]) if all(p.uvs is not None for p in parts) else None
    return Part(np.vstack([p.positions for p in parts]), np.vstack([p.normals for p in parts]),
                np.vstack([p.faces + o for p, o in zip(parts, offsets)]), parts[0].material, uvs)


def placed(parts: list[Part]) -> list[Part]:
    """The parts moved so that the asset's lowest point is at y = 0 and its bounding box centred on x = z = 0."""
    everything = np.vstack([p.positions for p in parts])
    lo, hi = everything.min(axis=0), everything.max(axis=0)
    shift = np.array([-(lo[0] + hi[0]) / 2, -lo[1], -(lo[2] + hi[2]) / 2])
    for p in parts:
        p.positions = p.positions + shift
    return parts


# ---------------------------------------------------------------- textures


def png_bytes(array: np.ndarray) -> bytes:
    """Lossless PNG of a uint8 image, without time stamps (the same bytes every build)."""
    out = io.BytesIO()
    Image.fromarray(array).save(out, format="PNG", optimize=True)
    return out.getvalue()


def rgb_png(data: bytes) -> bytes:
    """A palette PNG as an RGB one (the same colours): glTF readers need not expand palettes."""
    return png_bytes(np.asarray(Image.open(io.BytesIO(data)).convert("RGB")))


def normal_map_from_height(height: np.ndarray, relief_m: float, texel_m: float) -> np.ndarray:
    """A tangent-space normal map (glTF convention) of a height field, by Sobel gradients.

    Parameters
    ----------
    height : ndarray, shape (H, W)
        Height in [0, 1], row 0 the top of the image.
    relief_m : float
        Height in metres of a texel of value 1 above one of value 0.
    texel_m : float
        Size of one texel on the surface, metres.

    Returns
    -------
    ndarray, shape (H, W, 3), uint8
        Red +x along +u (image right), green +y towards the top of the image,
        blue out of the surface; a component c is stored as (c + 1) / 2.
    """
    from scipy import ndimage

    # Sobel's 3x3 kernels sum to 8 x the central difference over 2 texels: / 8 gives d(height)/d(texel)
    dh_dcol = ndimage.sobel(height, axis=1, mode="wrap") / 8.0 * relief_m / texel_m
    dh_drow = ndimage.sobel(height, axis=0, mode="wrap") / 8.0 * relief_m / texel_m
    # the surface z = h(x, y) with x = col, y = -row (up): n ~ (-dh/dx, -dh/dy, 1) = (-dh/dcol, +dh/drow, 1)
    n = np.stack([-dh_dcol, dh_drow, np.ones_like(height)], axis=-1)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    return np.clip(np.rint((n + 1.0) * 127.5), 0, 255).astype(np.uint8)


# ---------------------------------------------------------------- the set


def material(name: str, color=(1.0, 1.0, 1.0), roughness=0.5, metallic=0.0) -> dict:
    """A glTF metallic-roughness material's values (colours linear)."""
    return {"name": name, "color": tuple(color), "roughness": roughness, "metallic": metallic}


def build_all(pbd: Path, hdri_pkg: Path | None) -> tuple[list[Built], dict[str, bytes]]:
    """Every asset of the set, and the HDRI files by name."""
    src = f"PyPI pybullet {PYBULLET_VERSION}: pybullet_data/"
    built = []

    # the table: pybullet's table.urdf, a top 1.5 x 1.0 x 0.05 m at z = 0.6 and four 0.1 x 0.1 x 0.58 m legs, each table.obj (a unit cube) scaled
    table_png = (pbd / "table/table.png").read_bytes()
    wood = material("table", roughness=0.6)
    parts = []
    for xyz, s in [((0, 0, 0.6), (1.5, 1.0, 0.05))] + [((x, y, 0.29), (0.1, 0.1, 0.58)) for x in (-0.65, 0.65) for y in (-0.4, 0.4)]:
        for p in obj_parts(pbd / "table/table.obj", s, Z_UP_TO_Y_UP, wood, table_png):
            p.positions = p.positions + Z_UP_TO_Y_UP @ np.asarray(xyz, float)
            parts.append(p)
    built.append(Built("table", placed([merged(parts)]), src + "table/table.urdf, table.obj, table.png", "Erwin Coumans", BULLET_BSD,
                       "the URDF's five links merged into one mesh (top 0.625 m high); z-up to y-up; roughness 0.6 chosen here"))

    # the tray: tray_textured2.urdf scales its mesh by 0.5
    built.append(Built("tray", placed(obj_parts(pbd / "tray/tray_textured2.obj", 0.5, Z_UP_TO_Y_UP, material("tray", roughness=0.5),
                                                (pbd / "tray/tray.jpg").read_bytes())),
                       src + "tray/tray_textured2.urdf, tray_textured2.obj, tray.jpg", "Erwin Coumans", ZLIB,
                       "URDF scale 0.5 applied (0.59 x 0.59 x 0.13 m); z-up to y-up"))

    # a Jenga block: the URDF's 0.15 x 0.05 x 0.03 m is twice a real block; 0.075 x 0.025 x 0.015 m here
    built.append(Built("jenga_block", placed(obj_parts(pbd / "jenga/jenga.obj", (0.075, 0.025, 0.015), Z_UP_TO_Y_UP,
                                                       material("jenga", roughness=0.6), (pbd / "jenga/jenga.png").read_bytes())),
                       src + "jenga/jenga.urdf, jenga.obj, jenga.png", "Erwin Coumans", ZLIB,
                       "scaled to a real block, 0.075 x 0.025 x 0.015 m (the URDF's is twice that); z-up to y-up"))

    # a domino: real size in the file (6.35 x 25.4 x 50.8 mm), turned by the URDF's visual rpy = (0, 0, 1.57)
    c, s = np.cos(1.57), np.sin(1.57)
    rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    built.append(Built("domino", placed(obj_parts(pbd / "domino/domino.obj", 1.0, Z_UP_TO_Y_UP @ rz, material("domino", roughness=0.3),
                                                  (pbd / "domino/domino.jpg").read_bytes())),
                       src + "domino/domino.urdf, domino.obj, domino.jpg", "Erwin Coumans (domino/license.txt: cite PyBullet)", ZLIB,
                       "the URDF's visual rotation applied; z-up to y-up; roughness 0.3 chosen here"))

    # a mug: metres in the file; the URDF's colour (1, 0.2, 0.2)
    built.append(Built("mug", placed(obj_parts(pbd / "objects/mug.obj", 1.0, Z_UP_TO_Y_UP, material("mug", (1.0, 0.2, 0.2), roughness=0.3))),
                       src + "objects/mug.urdf, mug.obj", "Erwin Coumans", ZLIB,
                       "the URDF's colour as the base colour; z-up to y-up; roughness 0.3 chosen here"))

    # a football: the file's is 1 m across; a size-5 ball is 0.22 m (FIFA: 68-70 cm circumference)
    built.append(Built("football", placed(obj_parts(pbd / "soccerball.obj", 0.22, Z_UP_TO_Y_UP, material("football", roughness=0.45),
                                                    (pbd / "colors16.png").read_bytes())),
                       src + "soccerball.urdf, soccerball.obj, colors16.png", "Erwin Coumans", ZLIB,
                       "scaled from 1 m to 0.22 m across (a size-5 ball); z-up to y-up"))

    # a ring: torus_textured.obj (y up already, 1.5 m across) scaled to a 0.15 m deck-quoit ring, cube.png as its texture
    built.append(Built("ring", placed(obj_parts(pbd / "torus/torus_textured.obj", 0.1, np.eye(3), material("ring", roughness=0.4),
                                                rgb_png(mtl_texture(pbd / "torus/torus_textured.obj").read_bytes()))),
                       src + "torus/torus_textured.obj, torus_textured.mtl, cube.png", "Yunfei Bai (Bullet)", ZLIB,
                       "scaled from 1.5 m to 0.15 m across; already y-up; cube.png's palette expanded to RGB (same colours)"))

    # three of the 1000 procedural blobs (random_urdfs/NNN: mesh x 0.015 and a colour in the URDF)
    for k in ("000", "001", "002"):
        urdf = (pbd / f"random_urdfs/{k}/{k}.urdf").read_text()
        rgba = [float(v) for v in re.search(r'rgba="([^"]+)"', urdf).group(1).split()]
        built.append(Built(f"blob_{k}", placed(obj_parts(pbd / f"random_urdfs/{k}/{k}.obj", 0.015, Z_UP_TO_Y_UP,
                                                         material(f"blob_{k}", rgba[:3], roughness=0.35))),
                           src + f"random_urdfs/{k}/{k}.urdf, {k}.obj", "Bullet contributors (procedural objects of PyBullet's grasping gym)", ZLIB,
                           "the URDF's scale 0.015 and colour applied; z-up to y-up; roughness 0.35 chosen here"))

    # an exposed-aggregate paving slab, 0.30 x 0.03 x 0.30 m, from scikit-image's CC0 gravel photograph
    import skimage
    import skimage.data

    if skimage.__version__ != SKIMAGE_VERSION:
        sys.exit(f"tools/make_assets.py: scikit-image {skimage.__version__} installed, the asset set is built from {SKIMAGE_VERSION}")
    gravel = skimage.data.gravel().astype(np.float64) / 255.0  # (512, 512), grey
    side_m = 0.30
    texel_m = side_m / gravel.shape[1]
    # base colour: the photograph's grey times a warm stone tint, as sRGB bytes (the texture is sRGB by glTF's rule)
    tint = np.array([1.0, 0.93, 0.82])
    base = np.clip(np.rint(gravel[..., None] * tint * 255.0), 0, 255).astype(np.uint8)
    normal = normal_map_from_height(gravel, relief_m=0.004, texel_m=texel_m)
    slab = material("gravel_slab", roughness=0.85)
    slab["normal_texture"] = png_bytes(normal)
    built.append(Built("gravel_slab", placed([box_part((side_m, 0.03, side_m), (0, 0.015, 0), slab, png_bytes(base), 1.0 / side_m)]),
                       f"PyPI scikit-image {SKIMAGE_VERSION}: skimage.data.gravel() (CC0Textures Gravel04)", "CC0Textures (ambientCG), via scikit-image", "CC0-1.0",
                       "grey photograph tinted (1, 0.93, 0.82) as the base colour; its luminance taken as height (4 mm relief) "
                       "and turned into a tangent-space normal map by Sobel gradients (tools/make_assets.py normal_map_from_height); "
                       "on a 0.30 x 0.03 x 0.30 m box, one image per 0.30 m"))

    hdris = {name: clamped_exr(data_uri_bytes(hdri_pkg / f"hdri/{name}.exr.js")) for name in HDRIS}
    return built, hdris


def clamped_exr(data: bytes) -> bytes:
    """The EXR with its negative texels set to 0, rewritten losslessly (half floats, ZIP).

    The package's lossy DWAB compression and its resize ring around bright
    texels, leaving a few slightly negative radiances that an emitter must
    not have.
    """
    import OpenEXR

    with tempfile.TemporaryDirectory() as tmp:
        src, dst = Path(tmp) / "in.exr", Path(tmp) / "out.exr"
        src.write_bytes(data)
        with OpenEXR.File(str(src)) as f:
            rgb = np.maximum(f.channels()["RGB"].pixels, 0).astype(np.float16)
        header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
        with OpenEXR.File(header, {c: np.ascontiguousarray(rgb[..., i]) for i, c in enumerate("RGB")}) as f:
            f.write(str(dst))
        return dst.read_bytes()


# ---------------------------------------------------------------- glTF writing


def glb_bytes(asset: Built) -> bytes:
    """A self-contained binary glTF of one asset: one node, one mesh, a primitive per part, textures embedded."""
    blob = bytearray()
    gltf = pygltflib.GLTF2(asset=pygltflib.Asset(version="2.0", generator="render tools/make_assets.py",
                                                 copyright=f"{asset.author}; {asset.licence}; source: {asset.source}"))
    gltf.samplers.append(pygltflib.Sampler(magFilter=pygltflib.LINEAR, minFilter=pygltflib.LINEAR_MIPMAP_LINEAR,
                                           wrapS=pygltflib.REPEAT, wrapT=pygltflib.REPEAT))
    images: dict[bytes, int] = {}

    def view(data: bytes, target=None) -> int:
        while len(blob) % 4:
            blob.append(0)
        gltf.bufferViews.append(pygltflib.BufferView(buffer=0, byteOffset=len(blob), byteLength=len(data), target=target))
        blob.extend(data)
        return len(gltf.bufferViews) - 1

    def accessor(array: np.ndarray, kind: str, component: int, target, bounds=False) -> int:
        idx = view(array.tobytes(), target)
        acc = pygltflib.Accessor(bufferView=idx, componentType=component, count=len(array), type=kind)
        if bounds:
            acc.min = array.min(axis=0).tolist()
            acc.max = array.max(axis=0).tolist()
        gltf.accessors.append(acc)
        return len(gltf.accessors) - 1

    def texture(data: bytes) -> int:
        if data not in images:
            mime = "image/png" if data[:8] == b"\x89PNG\r\n\x1a\n" else "image/jpeg"
            gltf.images.append(pygltflib.Image(bufferView=view(data), mimeType=mime))
            gltf.textures.append(pygltflib.Texture(sampler=0, source=len(gltf.images) - 1))
            images[data] = len(gltf.textures) - 1
        return images[data]

    primitives = []
    for part in asset.parts:
        m = part.material
        pbr = pygltflib.PbrMetallicRoughness(baseColorFactor=[*map(float, m["color"]), 1.0],
                                             metallicFactor=float(m["metallic"]), roughnessFactor=float(m["roughness"]))
        if m.get("texture") is not None:
            pbr.baseColorTexture = pygltflib.TextureInfo(index=texture(m["texture"]))
        mat = pygltflib.Material(name=m["name"], pbrMetallicRoughness=pbr)
        if m.get("normal_texture") is not None:
            mat.normalTexture = pygltflib.NormalMaterialTexture(index=texture(m["normal_texture"]), scale=1.0)
        gltf.materials.append(mat)
        attributes = pygltflib.Attributes(
            POSITION=accessor(part.positions.astype(np.float32), "VEC3", pygltflib.FLOAT, pygltflib.ARRAY_BUFFER, bounds=True),
            NORMAL=accessor(part.normals.astype(np.float32), "VEC3", pygltflib.FLOAT, pygltflib.ARRAY_BUFFER))
        if part.uvs is not None:
            attributes.TEXCOORD_0 = accessor(part.uvs.astype(np.float32), "VEC2", pygltflib.FLOAT, pygltflib.ARRAY_BUFFER)
        if part.tangents is not None and m.get("normal_texture") is not None:
            attributes.TANGENT = accessor(part.tangents.astype(np.float32), "VEC4", pygltflib.FLOAT, pygltflib.ARRAY_BUFFER)
        indices = accessor(part.faces.astype(np.uint32).reshape(-1), "SCALAR", pygltflib.UNSIGNED_INT, pygltflib.ELEMENT_ARRAY_BUFFER)
        primitives.append(pygltflib.Primitive(attributes=attributes, indices=indices, material=len(gltf.materials) - 1))
    gltf.meshes.append(pygltflib.Mesh(name=asset.name, primitives=primitives))
    gltf.nodes.append(pygltflib.Node(name=asset.name, mesh=0))
    gltf.scenes.append(pygltflib.Scene(nodes=[0]))
    gltf.scene = 0
    while len(blob) % 4:
        blob.append(0)
    gltf.buffers.append(pygltflib.Buffer(byteLength=len(blob)))
    gltf.set_binary_blob(bytes(blob))
    return b"".join(gltf.save_to_bytes())


# ---------------------------------------------------------------- the licence table


def licences_md(built: list[Built], hdri_names) -> str:
    """assets/LICENSES.md: one row per shipped file."""
    rows = ["| file | source (package, version, path) | author | licence | changes |", "|---|---|---|---|---|"]
    for b in built:
        rows.append(f"| {b.name}.glb | {b.source} | {b.author} | {b.licence} | {b.changes} |")
    for name in hdri_names:
        rows.append(f"| hdri/{name}.exr | npm {PMNDRS}: hdri/{name}.exr.js (a base64 EXR, 512 x 256, DWAB) | Poly Haven, resized by pmndrs | "
                    "CC0-1.0 (the package's LICENSE; Poly Haven's HDRIs are CC0) | decoded from base64; negative texels (the package's "
                    "DWAB and resize ringing, < 0.005 % of the energy) set to 0; rewritten as half-float ZIP (lossless) |")
    head = [
        "# Licences of the shipped assets",
        "",
        "Written by `tools/make_assets.py` (do not edit by hand: rebuild). Every file below is made from a package of a",
        "public registry at the version given; pybullet_data's folders carry Bullet's zlib licence (pybullet's",
        "LICENSE.txt: the repository is zlib except Extras/ and examples/ThirdPartyLibs/; bullet3's data/LICENSE.txt,",
        "data/jenga/LICENSE.txt, pybullet_data/domino/license.txt) or, for the table, the BSD-style licence of",
        "bullet3's data/table/license.txt. Colours and roughness that the sources do not state were chosen here and",
        "are listed as changes. See docs/assets.md.",
        "",
    ]
    tail = [
        "",
        "## Licence texts",
        "",
        "**zlib** (Bullet Continuous Collision Detection and Physics Library, http://bulletphysics.org):",
        "This software is provided 'as-is', without any express or implied warranty. In no event will the authors be held",
        "liable for any damages arising from the use of this software. Permission is granted to anyone to use this software",
        "for any purpose, including commercial applications, and to alter it and redistribute it freely, subject to the",
        "following restrictions: 1. The origin of this software must not be misrepresented; you must not claim that you",
        "wrote the original software. If you use this software in a product, an acknowledgment in the product documentation",
        "would be appreciated but is not required. 2. Altered source versions must be plainly marked as such, and must not",
        "be misrepresented as being the original software. 3. This notice may not be removed or altered from any source",
        "distribution.",
        "",
        "**BSD-style, the table** (Copyright (c) 2017, Erwin Coumans, Google Inc. All rights reserved.):",
        "Redistribution and use in source and binary forms, with or without modification, are permitted provided that the",
        "following conditions are met: 1. Redistributions or derived work must retain this copyright notice, this list of",
        "conditions and the following disclaimer. 2. Redistributions in binary form must reproduce the above copyright",
        "notice, this list of conditions and the following disclaimer in the documentation and/or other materials provided",
        "with the distribution. THIS SOFTWARE IS PROVIDED BY THE COPYRIGHT HOLDERS AND CONTRIBUTORS \"AS IS\" AND ANY EXPRESS",
        "OR IMPLIED WARRANTIES, INCLUDING, BUT NOT LIMITED TO, THE IMPLIED WARRANTIES OF MERCHANTABILITY AND FITNESS FOR A",
        "PARTICULAR PURPOSE ARE DISCLAIMED. IN NO EVENT SHALL THE COPYRIGHT HOLDER OR CONTRIBUTORS BE LIABLE FOR ANY DIRECT,",
        "INDIRECT, INCIDENTAL, SPECIAL, EXEMPLARY, OR CONSEQUENTIAL DAMAGES (INCLUDING, BUT NOT LIMITED TO, PROCUREMENT OF",
        "SUBSTITUTE GOODS OR SERVICES; LOSS OF USE, DATA, OR PROFITS; OR BUSINESS INTERRUPTION) HOWEVER CAUSED AND ON ANY",
        "THEORY OF LIABILITY, WHETHER IN CONTRACT, STRICT LIABILITY, OR TORT (INCLUDING NEGLIGENCE OR OTHERWISE) ARISING IN",
        "ANY WAY OUT OF THE USE OF THIS SOFTWARE, EVEN IF ADVISED OF THE POSSIBILITY OF SUCH DAMAGE.",
        "",
        "**CC0-1.0**: Creative Commons Zero 1.0 Universal, https://creativecommons.org/publicdomain/zero/1.0/ (no rights reserved).",
        "",
    ]
    return "\n".join(head + rows + tail)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="rebuild in memory and fail if assets/ differs")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        built, hdris = build_all(pybullet_data_dir(), pmndrs_package(Path(tmp)))
    files = {f"{b.name}.glb": glb_bytes(b) for b in built}
    files.update({f"hdri/{name}.exr": data for name, data in hdris.items()})
    files["LICENSES.md"] = licences_md(built, hdris).encode()
    if args.check:
        bad = [name for name, data in files.items() if not (ASSETS / name).is_file() or (ASSETS / name).read_bytes() != data]
        extra = sorted(str(p.relative_to(ASSETS)) for p in ASSETS.rglob("*") if p.is_file() and str(p.relative_to(ASSETS)) not in files)
        for name in bad + extra:
            print(f"assets/{name}: differs from tools/make_assets.py's build")
        return 1 if bad or extra else 0
    for name, data in files.items():
        path = ASSETS / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data)
    print(json.dumps({name: len(data) for name, data in files.items()}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
