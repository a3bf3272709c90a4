"""The ``"objects"`` block of a frame's JSON: every object's pose, boxes, pixel counts and masks.

Poses and projected 3D boxes are at ``time_s`` (the frame's start, like
the JSON's camera ``R``, ``t`` and the boards); the masks come from the
ground-truth chief rays, each row at the middle of its exposure, so with
motion during the exposure (camera motion, ``velocity_mps``, a rolling
shutter) the two may differ by the motion within the exposure.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..camera.projection import PERSPECTIVE, world_to_camera
from . import geometry, masks

if TYPE_CHECKING:
    from ..camera.model import CameraModel
    from ..scene.description import Scene


def corners_2d(cam: CameraModel, corners_w: np.ndarray) -> list:
    """Pixels of world points through the full camera model, ``None`` where it has no image of one.

    A perspective camera (pinhole, thin lens) has none of a point at or
    behind its centre's plane (``Z <= 0``; ``cv2.projectPoints`` would give
    the mirror image).
    """
    with np.errstate(all="ignore"):
        uv = cam.project(corners_w)
    ok = np.all(np.isfinite(uv), axis=1)
    if cam.model in PERSPECTIVE:
        ok &= world_to_camera(corners_w, cam.R, cam.t)[:, 2] > 0
    return [[float(u), float(v)] if good else None for (u, v), good in zip(uv, ok)]


def objects_block(scene: Scene, cam: CameraModel, ids: np.ndarray, amodal: np.ndarray, time_s: float = 0.0) -> dict:
    """Labels of every object of ``scene`` in one frame.

    Parameters
    ----------
    scene : render.scene.description.Scene
        The frame's scene (its objects' poses for this frame).
    cam : render.camera.model.CameraModel
        The frame's camera.
    ids : ndarray (H, W) of uint32
        The instance-id image (``mask.ID``; 0 background).
    amodal : ndarray (N, H, W) of bool
        Each object alone (:meth:`render.engine.core.Engine.amodal_masks`).
    time_s : float
        Seconds since the frame's start: the instant of the poses.

    Returns
    -------
    dict
        ``{object name: {"id", "shape", "R_m2c" (3x3), "t_m2c" (m),
        "box3d_model_m" ({"min", "max"}: the model-frame box, m),
        "box3d_corners_2d" (8 x [u, v] or null, corner order of
        :func:`render.labels.geometry.box_corners`), "bbox_amodal",
        "bbox_visible" ([x, y, w, h] px or null, :mod:`render.labels.masks`),
        "px_amodal", "px_visible", "visible_fraction" (px_visible /
        px_amodal, 0 when px_amodal is 0), "mask_amodal_rle",
        "mask_visible_rle" (COCO compressed RLE), and for an asset "asset":
        {"file", "sha256", "units"}}}``. Everything 2D is
        inside the image: an object cut by the border counts only its
        pixels in the image.
    """
    out = {}
    for iid, obj in enumerate(scene.objects, start=1):
        visible, alone = ids == iid, amodal[iid - 1]
        px_visible, px_amodal = int(visible.sum()), int(alone.sum())
        R_m2c, t_m2c = geometry.pose_in_camera(obj, cam.R, cam.t, time_s)
        lo, hi = geometry.model_box(obj)
        R_obj, p = geometry.model_to_world(obj, time_s)
        out[obj.name] = entry = {
            "id": iid,
            "shape": obj.shape,
            "R_m2c": R_m2c.tolist(),
            "t_m2c": t_m2c.tolist(),
            "box3d_model_m": {"min": lo.tolist(), "max": hi.tolist()},
            "box3d_corners_2d": corners_2d(cam, geometry.box_corners(lo, hi) @ R_obj.T + p),
            "bbox_amodal": masks.bbox(alone),
            "bbox_visible": masks.bbox(visible),
            "px_amodal": px_amodal,
            "px_visible": px_visible,
            "visible_fraction": px_visible / px_amodal if px_amodal else 0.0,
            "mask_amodal_rle": masks.rle(alone),
            "mask_visible_rle": masks.rle(visible),
        }
        if obj.shape == "asset":
            entry["asset"] = asset_entry(obj)
    return out


def asset_entry(obj) -> dict:
    """An asset object's ``"asset"`` entry: ``{"file", "sha256", "units"}`` (the file as the scene resolved it), and ``"node"`` for one node of it."""
    from ..scene.asset_import import read_asset

    entry = {"file": str(obj.file), "sha256": read_asset(obj.file, obj.units).sha256, "units": obj.units}
    if obj.node is not None:
        entry["node"] = obj.node
    return entry


def xml_objects_block(objects: list, cam: CameraModel, ids: np.ndarray) -> dict:
    """Labels of the top-level shapes of a Mitsuba XML scene (instances included) in one frame.

    Each object's model frame is its shape's local frame scaled by the
    column norms ``scale`` of its ``to_world`` (so that ``to_world = [R_obj
    diag(scale) | p]`` and the pose is a pure rotation and translation, as
    for our scene format): ``X_c = R_m2c X_m + t_m2c`` with ``R_m2c = R
    R_obj`` and ``t_m2c = R p + t``. A ``to_world`` that is not a rotation
    times a per-axis scale (a shear or a mirror) has no such pose:
    ``R_m2c`` and ``t_m2c`` are then ``null``. The file describes no extent
    that the labels could read without Mitsuba, and an ``instance`` cannot
    be rendered alone, so there are no 3D or amodal boxes: the 2D labels
    come from the ``mask.ID`` image.

    Parameters
    ----------
    objects : list of render.scene.mitsuba_xml.XmlObject
        Instance ids 1..N in list order.
    cam : render.camera.model.CameraModel
    ids : ndarray (H, W) of uint32
        The instance-id image.

    Returns
    -------
    dict
        ``{name: {"id", "shape", "group" (the shapegroup of an instance, or
        null), "to_world" (4x4, the file's, float64), "scale" (3,),
        "R_m2c", "t_m2c" (m), "bbox_visible", "px_visible",
        "mask_visible_rle"}}``.
    """
    R, t = np.asarray(cam.R, float), np.asarray(cam.t, float)
    out = {}
    for iid, obj in enumerate(objects, start=1):
        linear, p = obj.to_world[:3, :3], obj.to_world[:3, 3]
        scale = np.linalg.norm(linear, axis=0)
        R_obj = linear / np.where(scale > 0, scale, 1.0)
        rigid = bool(np.all(scale > 0) and np.allclose(R_obj.T @ R_obj, np.eye(3), atol=1e-9) and np.linalg.det(R_obj) > 0)
        visible = ids == iid
        out[obj.name] = {
            "id": iid,
            "shape": obj.type,
            "group": obj.group,
            "to_world": obj.to_world.tolist(),
            "scale": scale.tolist(),
            "R_m2c": (R @ R_obj).tolist() if rigid else None,
            "t_m2c": (R @ p + t).tolist() if rigid else None,
            "bbox_visible": masks.bbox(visible),
            "px_visible": int(visible.sum()),
            "mask_visible_rle": masks.rle(visible),
        }
    return out
