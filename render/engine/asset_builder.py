"""An imported asset (:class:`render.scene.asset_data.Asset`) as Mitsuba shapes: one ``shapegroup``, one ``instance``.

Each :class:`~render.scene.asset_data.MeshPart` becomes an ``mi.Mesh``
built from its arrays (positions in the asset frame, faces, vertex
normals, texture coordinates), all of them in one ``shapegroup``; the
object is the ``instance`` of that group whose ``to_world`` is the object's
placement (:func:`render.engine.scene_builder.object_to_world`) and whose
id is the object's ``obj<N>``. Moving the asset between frames changes that
one ``to_world`` through ``mi.traverse`` (data, no recompile).

Conventions and limits (Mitsuba 3.9.1):

* Texture coordinates go in as glTF has them: Mitsuba's ``bitmap`` reads
  ``(u, v) = (0, 0)`` at the top-left texel (row 0), ``v`` growing
  downwards, the glTF convention (checked by
  ``tests/engine/test_assets.py``).
* A ``shapegroup`` refuses emitters ("Instancing of emitters is not
  supported"): a part whose material emits is not instanced but built as a
  mesh of its own, its vertices in world space, under the id
  ``obj<N>_emitter<k>`` (:func:`emitter_key`); it carries the object's
  instance id, and moving the object re-poses its vertices.
* Vertex colours (COLOR_0) multiply a constant base colour: the product is
  the mesh attribute ``vertex_color`` read by a ``mesh_attribute``
  texture. Mitsuba has no texture-times-texture node, so with a base colour
  texture the vertex colours are not used.
* Tangents are not passed: Mitsuba's ``normalmap`` builds its frame from
  the UV parametrisation (DESIGN.md).
* A Mitsuba mesh has one set of texture coordinates: the part carries
  TEXCOORD_1 when every texture of its material reads set 1, else
  TEXCOORD_0 (a material mixing the two sets reads set 0 throughout).
* Materials are :mod:`render.engine.materials`' (``principled_bsdf``,
  ``emitter_of``); one BSDF object per material, shared by its parts.
* An object with materials of its own (``own``, a dataset's placed
  objects whose materials vary per instance, :mod:`render.dataset.placed_materials`)
  is not instanced: Mitsuba's ``instance`` has no BSDF of its own, so
  per-instance BSDFs need per-instance meshes. Its parts are world-space
  meshes under the ids ``obj<N>_mesh<k>`` (:func:`mesh_key`), re-posed as
  an emissive part is (a shapegroup per object would do too, but Dr.Jit
  traces every shapegroup's nested calls anew in every launch: measured,
  75 of them added 3.3 s to a 64 x 48 frame's render, world-space meshes
  nothing). In each of the file's materials the fields of
  :data:`OWN_FIELDS` it is given become constants (their textures, and a
  base colour's vertex colours, are dropped) or, for ``base_color.file``,
  an image on the mesh's texture coordinates; the frame sets them through
  ``mi.traverse`` of the BSDF (:func:`own_parameter`). Its other fields
  stay the file's.
"""

from __future__ import annotations

import dataclasses
import re
from typing import TYPE_CHECKING

import mitsuba as mi
import numpy as np

if TYPE_CHECKING:
    from ..scene.asset_data import Asset, MeshPart, PrincipledMaterial

_WORLD_PART = re.compile(r"^obj(\d+)_(?:emitter|mesh)\d+$")
#: the material fields an object's own materials take per frame -> the BSDF parameter (below the ``principled``) set
OWN_FIELDS = {"base_color": "base_color.value", "base_color.file": "base_color.data",
              "roughness": "roughness.value", "metallic": "metallic.value"}


def emitter_key(instance_id: int, k: int) -> str:
    """The shape id of an asset's k-th emissive part (not instanced: world-space vertices)."""
    return f"obj{instance_id}_emitter{k}"


def mesh_key(instance_id: int, k: int) -> str:
    """The shape id of the k-th part of an asset with materials of its own (not instanced: world-space vertices)."""
    return f"obj{instance_id}_mesh{k}"


def world_part_instance(shape_id: str) -> int:
    """The instance id in a world-space part's shape id (an emissive part's, an own-material asset's; 0 when it is not one)."""
    m = _WORLD_PART.match(shape_id)
    return int(m.group(1)) if m else 0


def _with_vertex_colors(bsdf: dict) -> dict:
    """``bsdf`` with its ``principled`` base colour read from the mesh attribute ``vertex_color`` (a copy)."""
    bsdf = dict(bsdf)
    if bsdf["type"] == "principled":
        bsdf["base_color"] = {"type": "mesh_attribute", "name": "vertex_color"}
    else:
        bsdf["bsdf"] = _with_vertex_colors(bsdf["bsdf"])
    return bsdf


def material_dicts(mat: PrincipledMaterial, vertex_colors: bool) -> tuple[dict, dict | None]:
    """The BSDF and the area emitter (or ``None``) of a part's material (:mod:`render.engine.materials`).

    With ``vertex_colors`` the ``principled`` base colour is the mesh
    attribute ``vertex_color`` (vertex colours times the constant base colour).
    """
    from .materials import emitter_of, principled_bsdf

    bsdf = principled_bsdf(mat)
    return (_with_vertex_colors(bsdf) if vertex_colors else bsdf), emitter_of(mat)


def own_material(mat: PrincipledMaterial, own: dict) -> PrincipledMaterial:
    """``mat`` with the constant fields of ``own`` (field -> load-time value) set: a copy, the file's other fields kept."""
    changes = {f: (tuple(v) if f == "base_color" else float(v)) for f, v in own.items() if f in ("base_color", "roughness", "metallic")}
    if "base_color.file" in own:
        changes["base_color"] = (1.0, 1.0, 1.0)  # replaced by the image in own_bsdf
    return dataclasses.replace(mat, **changes)


def _principled(bsdf: dict) -> dict:
    """The ``principled`` dict inside ``bsdf``'s wrappers (mask, twosided, normalmap, bumpmap)."""
    return bsdf if bsdf["type"] == "principled" else _principled(bsdf["bsdf"])


def own_bsdf(mat: PrincipledMaterial, own: dict) -> dict:
    """The BSDF dict of ``mat`` as an object with materials of its own has it (:func:`own_material`).

    ``own["base_color.file"]``, when given, is the Mitsuba texture dict the
    base colour reads at load time (a scene's image texture:
    :func:`render.engine.scene_builder.texture_dict`).
    """
    from .materials import principled_bsdf

    bsdf = principled_bsdf(own_material(mat, own))
    if "base_color.file" in own:
        _principled(bsdf)["base_color"] = own["base_color.file"]
    return bsdf


def own_parameter(params, field: str) -> str | None:
    """The key of ``mi.traverse(bsdf)`` that sets ``field`` (:data:`OWN_FIELDS`) of an own material's BSDF (``None``: it has none)."""
    name = OWN_FIELDS[field]
    return next((k for k in params.keys() if k == name or k.endswith("." + name)), None)


def uv_set(mat: PrincipledMaterial | None) -> int:
    """The texture coordinate set (0 or 1) a part of material ``mat`` carries: 1 when every texture reads set 1."""
    sets = {v.texcoord for v in vars(mat).values() if hasattr(v, "texcoord")} if mat is not None else set()
    return 1 if sets == {1} else 0


def _asset_frame(part: MeshPart) -> tuple:
    """A part's positions and normals in the asset frame (float64): what a world-space part is re-posed from."""
    normals = None if part.normals is None else np.asarray(part.normals, np.float64)
    return np.asarray(part.positions, np.float64), normals


def _mesh(name: str, part: MeshPart, bsdf, emitter, matrix: np.ndarray | None, base_color, uv: int = 0) -> mi.Mesh:
    """An ``mi.Mesh`` of ``part`` (``matrix``: world-space vertices, for a part that cannot be instanced; ``uv``: its UV set)."""
    positions, normals = part.positions, part.normals
    texcoords = part.uv1 if uv == 1 and part.uv1 is not None else part.uv0
    if matrix is not None:
        linear = matrix[:3, :3]
        positions = positions @ linear.T + matrix[:3, 3]
        if normals is not None:
            normals = normals @ np.linalg.inv(linear)
            normals = normals / np.linalg.norm(normals, axis=1, keepdims=True)
    props = mi.Properties()
    props["bsdf"] = bsdf if isinstance(bsdf, mi.BSDF) else mi.load_dict(bsdf)
    if emitter is not None:
        props["emitter"] = mi.load_dict(emitter)
    mesh = mi.Mesh(name, len(positions), len(part.faces), props, has_vertex_normals=normals is not None,
                   has_vertex_texcoords=texcoords is not None)
    params = mi.traverse(mesh)
    params["vertex_positions"] = mi.Float(np.ascontiguousarray(positions, np.float32).ravel())
    params["faces"] = mi.UInt32(np.ascontiguousarray(part.faces, np.uint32).ravel())
    if normals is not None:
        params["vertex_normals"] = mi.Float(np.ascontiguousarray(normals, np.float32).ravel())
    if texcoords is not None:
        params["vertex_texcoords"] = mi.Float(np.ascontiguousarray(texcoords, np.float32).ravel())
    params.update()
    if base_color is not None:
        colors = np.asarray(part.colors, np.float64) * np.asarray(base_color, np.float64)
        mesh.add_attribute("vertex_color", 3, mi.Float(np.ascontiguousarray(colors, np.float32).ravel()))
    return mesh


def add_asset(d: dict, instance_id: int, asset: Asset, to_world: np.ndarray, override_bsdf: dict | None = None,
              shared: dict | None = None, shared_key=None, own: dict | None = None, frames: dict | None = None) -> list:
    """Put an asset into the scene dict ``d``: its ``shapegroup`` and the ``instance`` ``obj<N>`` placing it.

    Parameters
    ----------
    d : dict
        The Mitsuba scene dict being built.
    instance_id : int
        The object's instance id N.
    asset : render.scene.asset_data.Asset
    to_world : ndarray (4, 4)
        The asset frame -> world (the object's placement).
    override_bsdf : dict, optional
        A BSDF that replaces every material of the file (the object's ``material``).
    shared : dict, optional
        Shapegroups already built in this scene, by ``shared_key``: objects
        of the same file, node and material instance one group (a dataset's
        pool of placed copies, :mod:`render.dataset.placed`), so its meshes
        are held once. Emissive parts are world-space meshes of each object.
    shared_key : hashable, optional
        This object's key in ``shared``.
    own : dict, optional
        Materials of its own: field of :data:`OWN_FIELDS` -> its load-time
        value (an RGB triple, a number, an image's texture dict). The object's
        parts become world-space meshes of its own (:func:`mesh_key`; no
        shapegroup, ``shared`` is not used) and each material of the file
        becomes :func:`own_bsdf`.
    frames : dict, optional
        Filled with shape id -> ``(positions (n, 3), normals (n, 3) or None)``
        in the asset frame (m, float64) of each world-space part: a frame
        re-poses it from these, not from its load-time float32 vertices (a
        parked slot's, scaled by 1e-6 far from the origin, keep too few bits).

    Returns
    -------
    list of mi.BSDF
        The BSDFs of this object's materials, one per material (with ``own``: its own, set per frame).
    """
    from ..scene.asset_data import PrincipledMaterial
    from .materials import emitter_of

    key = f"obj{instance_id}"  # scene_builder.shape_key, the id every object's shape has
    if own is not None:
        shared = None  # nothing of it is shared: its parts are meshes of its own
    group_obj = shared.get(shared_key) if shared is not None else None
    default = PrincipledMaterial()
    group, emitting = {"type": "shapegroup"}, 0
    made = {}
    recoloured = own is not None and bool(own.keys() & {"base_color", "base_color.file"})  # vertex colours dropped
    for k, part in enumerate(asset.parts):
        mat = asset.materials[part.material] if part.material is not None else default
        constant = not hasattr(mat.base_color, "data")
        colors = part.colors is not None and constant and override_bsdf is None and not recoloured
        cache = (part.material, colors)
        if cache not in made:  # one BSDF object per material: shared by its parts
            if override_bsdf is not None:
                bsdf, emitter = override_bsdf, None
            elif own is not None:
                bsdf, emitter = own_bsdf(mat, own), emitter_of(mat)
            else:
                bsdf, emitter = material_dicts(mat, colors)
            made[cache] = mi.load_dict(bsdf), emitter
        bsdf, emitter = made[cache]
        base = (mat.base_color if not isinstance(mat.base_color, (int, float)) else (mat.base_color,) * 3) if colors else None
        if own is not None and emitter is None:
            d[mesh_key(instance_id, k)] = _mesh(mesh_key(instance_id, k), part, bsdf, None, to_world, base, uv_set(own_material(mat, own)))
            if frames is not None:
                frames[mesh_key(instance_id, k)] = _asset_frame(part)
        elif emitter is None:
            if group_obj is not None:  # the shared group holds it already
                continue
            group[f"part{k}"] = _mesh(f"{key}_part{k}", part, bsdf, None, None, base, uv_set(None if override_bsdf else mat))
        else:
            ekey = emitter_key(instance_id, emitting)
            d[ekey] = _mesh(ekey, part, bsdf, emitter, to_world, base, uv_set(mat))
            if frames is not None:
                frames[ekey] = _asset_frame(part)
            emitting += 1
    if group_obj is None and len(group) > 1:
        d[f"{key}_group"] = group_obj = mi.load_dict(group)
        if shared is not None:
            shared[shared_key] = group_obj
    if group_obj is not None:
        d[key] = {"type": "instance", "shape": group_obj, "to_world": mi.ScalarTransform4f(np.asarray(to_world, float).tolist())}
    return [bsdf for bsdf, _ in made.values()]
