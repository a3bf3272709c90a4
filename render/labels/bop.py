"""BOP's ground truth: ``scene_gt.json``, ``scene_gt_info.json``, ``mask/``, ``mask_visib/``, ``models/``.

The format is the BOP toolkit's (``docs/bop_datasets_format.md`` of
``bop_toolkit``; the toolkit is not on PyPI, so the tests check the files
against that documentation and the toolkit's own conventions). A dataset
folder is one BOP scene: its images are ``frames/<im_id>.png``, depth
``depth/``, the files below next to ``scene_camera.json``.

* ``scene_gt.json``: per image id (the frame index, a string), one entry
  per scene object in instance-id order (``gt_id = id - 1``):
  ``cam_R_m2c`` (row-major 3x3), ``cam_t_m2c`` (mm), ``obj_id`` (the
  instance id; with assets, the asset file's id, :func:`obj_ids`). ``X_c = R_m2c X_m + t_m2c`` with ``X_m`` in the model
  frame of :mod:`render.labels.geometry`, in mm.
* ``scene_gt_info.json``: per image and gt, ``bbox_obj``, ``bbox_visib``
  (``[x, y, w, h]`` as BOP's ``calc_2d_bbox`` makes them: ``w = x_max -
  x_min``, one less than COCO's; ``[-1, -1, -1, -1]`` when empty),
  ``px_count_all`` (the object alone), ``px_count_valid`` (of those, the
  pixels whose depth PNG is not 0), ``px_count_visib`` (from ``mask.ID``),
  ``visib_fract``. Unlike the toolkit's ``calc_gt_info.py``, which renders
  each object on a canvas three times the image's size, the counts and
  boxes are of the part inside the image: an object cut by the border keeps
  a high ``visib_fract`` (it measures occlusion, not truncation).
* ``mask/<im_id>_<gt_id>.png`` (the object alone), ``mask_visib/...`` (its
  visible pixels): 8-bit, 255 on the object, 0 elsewhere (six digits each).
* ``models/obj_<obj_id>.ply`` (ASCII PLY, mm, angle-weighted vertex
  normals) and ``models/models_info.json`` (``diameter``: the largest
  distance between two vertices, ``min_x/y/z``, ``size_x/y/z``, mm) for the
  polygonal objects (boxes, rectangles, boards, meshes); spheres, disks and
  cylinders are analytic shapes with no mesh.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..io.images import write_png
from ..scene.bop_models import diameter
from . import masks

if TYPE_CHECKING:
    import trimesh

MM_PER_M = 1000.0
#: BOP's box of an object with no pixel
NO_BOX = [-1, -1, -1, -1]


def bop_box(box) -> list[int]:
    """BOP's ``[x, y, w, h]`` (``w = x_max - x_min``) of one of our boxes (:mod:`render.labels.masks`)."""
    if box is None:
        return list(NO_BOX)
    x, y, w, h = box
    return [x, y, w - 1, h - 1]


def obj_ids(objects) -> dict[str, int]:
    """The BOP ``obj_id`` of each scene object.

    Without assets it is the instance id. With assets, one asset file is one
    ``obj_id`` however many objects show it: a BOP model's own id
    (``obj_000005.ply`` -> 5, :func:`render.scene.ply_asset.bop_obj_id`),
    else the next id not taken by a BOP model, the files in sorted order;
    the other objects follow, numbered after the largest asset id in
    instance-id order.

    Parameters
    ----------
    objects : iterable of (name, instance id, asset file or None)
        Every object of every frame (names may repeat).
    """
    objects = list(objects)
    file_ids = asset_obj_ids(f for _, _, f in objects if f)
    if not file_ids:
        return {name: iid for name, iid, _ in objects}
    out, last = {}, max(file_ids.values())
    for name, _, f in sorted(objects, key=lambda o: o[1]):
        if name in out:
            continue
        if f:
            out[name] = file_ids[str(f)]
        else:
            last += 1
            out[name] = last
    return out


def asset_obj_ids(files) -> dict[str, int]:
    """The ``obj_id`` of each asset file: a BOP model's own, else the next id not taken by one, in sorted order."""
    from ..scene.ply_asset import bop_obj_id

    files = sorted({str(f) for f in files})
    file_ids = {f: bop_obj_id(f) for f in files}
    taken, next_id = {i for i in file_ids.values() if i is not None}, 1
    for f in files:
        if file_ids[f] is None:
            while next_id in taken:
                next_id += 1
            file_ids[f] = next_id
            taken.add(next_id)
    return file_ids


def _block_objects(frames: dict) -> list:
    return [(name, o["id"], o.get("asset", {}).get("file")) for _, block in sorted(frames.items()) for name, o in block.items()]


def scene_gt(frames: dict, known=()) -> dict:
    """``scene_gt.json`` of ``{im_id: objects block}`` (:func:`render.labels.objects.objects_block`); ``obj_id`` from :func:`obj_ids`.

    ``known`` adds objects (``(name, instance id, asset file or None)``)
    that may appear in no frame: every asset file a placement may place, so
    that each file's id is its rank among all of them, whichever frames
    were rendered. An asset object's ``obj_id`` is its file's (a placed
    name shows another file in another frame).
    """
    objects = [*known, *_block_objects(frames)]
    ids = obj_ids(objects)
    file_ids = asset_obj_ids(f for _, _, f in objects if f)
    out = {}
    for im_id, block in sorted(frames.items()):
        out[str(im_id)] = [{"cam_R_m2c": np.asarray(o["R_m2c"], float).ravel().tolist(),
                            "cam_t_m2c": (np.asarray(o["t_m2c"], float) * MM_PER_M).tolist(),
                            "obj_id": file_ids[o["asset"]["file"]] if "asset" in o else ids[name]}
                           for name, o in sorted(block.items(), key=lambda item: item[1]["id"])]
    return out


def scene_gt_info(frames: dict, valid_px: dict) -> dict:
    """``scene_gt_info.json`` of ``{im_id: objects block}``.

    ``valid_px[im_id][gt_id]`` is ``px_count_valid``: the object's
    pixels (alone) whose depth PNG holds a depth.
    """
    out = {}
    for im_id, block in sorted(frames.items()):
        rows = []
        for gt_id, o in enumerate(sorted(block.values(), key=lambda o: o["id"])):
            rows.append({"bbox_obj": bop_box(o["bbox_amodal"]), "bbox_visib": bop_box(o["bbox_visible"]),
                         "px_count_all": o["px_amodal"], "px_count_valid": int(valid_px[im_id][gt_id]),
                         "px_count_visib": o["px_visible"], "visib_fract": float(o["visible_fraction"])})
        out[str(im_id)] = rows
    return out


def valid_counts(block: dict, depth_mm: np.ndarray) -> list[int]:
    """Per gt (instance-id order), the pixels of the object alone where ``depth_mm`` is not 0."""
    has_depth = depth_mm > 0
    return [int(np.count_nonzero(masks.decode(o["mask_amodal_rle"]) & has_depth)) for o in sorted(block.values(), key=lambda o: o["id"])]


def write_masks(mask_dir: Path, visib_dir: Path, im_id: int, ids: np.ndarray, amodal: np.ndarray) -> dict:
    """Write one image's ``mask/`` and ``mask_visib/`` files.

    Parameters
    ----------
    mask_dir, visib_dir : pathlib.Path
        The two folders (``mask/`` and ``mask_visib/`` of a dataset, or a rig camera's sub-folders of them).
    im_id : int
        The image id (frame index).
    ids : ndarray (H, W) of uint32
        Instance ids (``mask.ID``).
    amodal : ndarray (N, H, W) of bool
        Each object alone.

    Returns
    -------
    dict of pathlib.Path
        ``bop_mask_<gt_id>`` and ``bop_mask_visib_<gt_id>`` -> file.
    """
    files = {}
    for gt_id, alone in enumerate(amodal):
        name = f"{im_id:06d}_{gt_id:06d}.png"
        files[f"bop_mask_{gt_id:06d}"] = mask_dir / name
        files[f"bop_mask_visib_{gt_id:06d}"] = visib_dir / name
        write_png(files[f"bop_mask_{gt_id:06d}"], masks.png(alone))
        write_png(files[f"bop_mask_visib_{gt_id:06d}"], masks.png(ids == gt_id + 1))
    return files


def model_mm(mesh_m: trimesh.Trimesh) -> trimesh.Trimesh:
    """A model-frame mesh in metres as BOP keeps models: millimetres."""
    out = mesh_m.copy()
    out.vertices = np.asarray(mesh_m.vertices, float) * MM_PER_M
    return out


def model_ply(mesh_mm: trimesh.Trimesh) -> bytes:
    """ASCII PLY of a mesh with its vertex normals (trimesh's angle-weighted ones), as BOP's models are."""
    from trimesh.exchange.ply import export_ply

    return export_ply(mesh_mm, encoding="ascii", vertex_normal=True)


def model_info(mesh_mm: trimesh.Trimesh) -> dict:
    """One ``models_info.json`` entry (mm): ``diameter``, ``min_x/y/z``, ``size_x/y/z``."""
    v = np.asarray(mesh_mm.vertices, float)
    lo, size = v.min(axis=0), np.ptp(v, axis=0)
    return {"diameter": diameter(v), "min_x": float(lo[0]), "min_y": float(lo[1]), "min_z": float(lo[2]),
            "size_x": float(size[0]), "size_y": float(size[1]), "size_z": float(size[2])}
