"""A dataset's cameras and labels in the formats other tools read: nerfstudio, COLMAP, BOP, COCO.

All are rebuilt from the manifest (each record carries its frame's
``K``, ``dist``, ``R``, ``t``: world -> camera, OpenCV axes, metres; the
object labels come from the frames' JSON, :mod:`render.labels`) and are
rewritten only when their content changes, so re-running a finished dataset
touches no file.

Pixel conventions: OpenCV (and this project, and BOP) put the centre of the
top-left pixel at (0, 0); COLMAP and nerfstudio put it at (0.5, 0.5), so
their principal point is ``cx + 0.5, cy + 0.5``. nerfstudio's poses are
camera-to-world in OpenGL axes (x right, y up, z backwards), COLMAP's
world-to-camera in OpenCV axes as a quaternion ``(qw, qx, qy, qz)`` and a
translation. Neither format has skew or an orthographic camera: for such
datasets ``transforms.json`` and ``colmap/`` are not written.

A fisheye (``cv2.fisheye``'s ``k1..k4``) is ``OPENCV_FISHEYE`` in both
(``fl_x fl_y cx cy k1 k2 k3 k4``; COLMAP ``fx fy cx cy k1 k2 k3 k4``; note
that COLMAP, like ``cv2.fisheye.projectPoints``, projects through ``X / Z``
and so cannot describe the part of a field beyond 90 degrees). An
equirectangular camera is nerfstudio's ``EQUIRECTANGULAR`` (``fl_x = w / 2``,
``fl_y = h``, ``cx = w / 2``, ``cy = h / 2``, the values nerfstudio's ray
generator maps to longitude and latitude); COLMAP has no such model, so
``colmap/`` is not written for it.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..io.atomic import write_text
from ..io.images import write_png

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

#: BOP's depth PNGs: uint16 millimetres; 0 = no depth (background or beyond 65.535 m)
DEPTH_SCALE_MM = 1.0
MAX_DEPTH_MM = 65535
#: OpenCV -> OpenGL camera axes (flip y and z)
CV_TO_GL = np.diag([1.0, -1.0, -1.0, 1.0])
#: nerfstudio's camera_model of our models (the others: OPENCV)
NERFSTUDIO_MODELS = {"fisheye": "OPENCV_FISHEYE", "equirectangular": "EQUIRECTANGULAR"}


def depth_png_mm(path: str | Path, z_m: np.ndarray) -> None:
    """Write planar depth ``z_m`` (H, W; metres, +inf background) as a 16-bit PNG in millimetres.

    Values round to the nearest millimetre; the background and depths beyond
    65.535 m become 0, which BOP and nerfstudio read as "no depth".
    """
    mm = np.rint(np.asarray(z_m, np.float64) * (1000.0 / DEPTH_SCALE_MM))
    valid = np.isfinite(mm) & (mm > 0) & (mm <= MAX_DEPTH_MM)
    write_png(path, np.where(valid, mm, 0).astype(np.uint16))


def rotation_to_quaternion(R: ArrayLike) -> np.ndarray:
    """Unit quaternion ``(w, x, y, z)`` of a rotation matrix, ``w >= 0`` (Shepperd's method)."""
    R = np.asarray(R, float)
    tr = np.trace(R)
    cases = [tr, R[0, 0], R[1, 1], R[2, 2]]
    k = int(np.argmax(cases))  # the largest component is computed from a well-conditioned sqrt
    if k == 0:
        w = math.sqrt(1.0 + tr) / 2.0
        q = [w, (R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w), (R[1, 0] - R[0, 1]) / (4 * w)]
    else:
        i, j, m = k - 1, k % 3, (k + 1) % 3
        s = math.sqrt(1.0 + 2.0 * R[i, i] - tr) / 2.0
        q = [0.0] * 4
        q[1 + i] = s
        q[0] = (R[m, j] - R[j, m]) / (4 * s)
        q[1 + j] = (R[j, i] + R[i, j]) / (4 * s)
        q[1 + m] = (R[m, i] + R[i, m]) / (4 * s)
    q = np.asarray(q)
    q /= np.linalg.norm(q)
    return -q if q[0] < 0 else q


def views(record: dict) -> list[dict]:
    """The images of one manifest record: itself, or for a rig one view per camera.

    A view is ``{"frame_index", "camera", "files", "rig_camera"}`` with the
    files of that camera (``frames/<camera>/<stem>.png``, ...) under their
    plain kinds; ``rig_camera`` is the camera's name (``None`` without a rig).
    COLMAP keeps every rig camera a camera of its own.
    """
    if "cameras" not in record:
        return [dict(record, rig_camera=None)]
    out = []
    for name, cam in record["cameras"].items():
        files = {k.split(".", 1)[1]: v for k, v in record["files"].items() if k.split(".", 1)[0] == name}
        out.append({"frame_index": record["frame_index"], "camera": cam, "files": files, "rig_camera": name})
    return out


def _image_name(record) -> str:
    files = record["files"]
    return files["png"]["path"] if "png" in files else files["exr"]["path"]


def camera_to_world_gl(R: ArrayLike, t: ArrayLike) -> np.ndarray:
    """4x4 camera-to-world matrix in OpenGL camera axes from world-to-camera ``R``, ``t`` (OpenCV)."""
    R, t = np.asarray(R, float), np.asarray(t, float)
    c2w = np.eye(4)
    c2w[:3, :3] = R.T
    c2w[:3, 3] = -R.T @ t
    return c2w @ CV_TO_GL


def _projection(cam) -> str:
    """The OpenCV projection a camera's ``K``, ``dist`` follow: its model, or for a real lens its fit's.

    A real lens (``model = "lens"``) states the OpenCV camera fitted to its
    chief rays: ``cv2.fisheye``'s 4 coefficients for a wide field, else
    ``cv2``'s 5 or 8 (render.camera.lens.fit).
    """
    if cam["model"] == "lens":
        return "fisheye" if len(cam["dist"]) == 4 else "pinhole"
    return cam["model"]


def _intrinsics_ns(cam) -> dict:
    """Nerfstudio's intrinsics of one camera (principal point +0.5, see the module docstring)."""
    if cam["model"] == "equirectangular":
        w, h = cam["width"], cam["height"]
        return {"fl_x": w / 2.0, "fl_y": float(h), "cx": w / 2.0, "cy": h / 2.0, "w": w, "h": h}
    if _projection(cam) == "fisheye":
        K, d = np.asarray(cam["K"], float), list(cam["dist"])
        return {"fl_x": K[0, 0], "fl_y": K[1, 1], "cx": K[0, 2] + 0.5, "cy": K[1, 2] + 0.5,
                "w": cam["width"], "h": cam["height"], "k1": d[0], "k2": d[1], "k3": d[2], "k4": d[3]}
    K, d = np.asarray(cam["K"], float), list(cam["dist"]) + [0.0] * 3
    out = {"fl_x": K[0, 0], "fl_y": K[1, 1], "cx": K[0, 2] + 0.5, "cy": K[1, 2] + 0.5,
           "w": cam["width"], "h": cam["height"], "k1": d[0], "k2": d[1], "p1": d[2], "p2": d[3]}
    if d[4]:
        out["k3"] = d[4]
    return out


def transforms_json(records: list[dict]) -> dict:
    """Nerfstudio's ``transforms.json``: shared intrinsics at the top, per-frame ones where they vary."""
    intr = [_intrinsics_ns(r["camera"]) for r in records]
    shared = all(i == intr[0] for i in intr)
    model = NERFSTUDIO_MODELS.get(_projection(records[0]["camera"]), "OPENCV")
    out = {"camera_model": model, **(intr[0] if shared else {})}
    frames = []
    for r, i in zip(records, intr):
        frame = {"file_path": _image_name(r), "transform_matrix": camera_to_world_gl(r["camera"]["R"], r["camera"]["t"]).tolist()}
        if "depth" in r["files"]:
            frame["depth_file_path"] = r["files"]["depth"]["path"]
        if not shared:
            frame.update(i)
        frames.append(frame)
    out["frames"] = frames
    return out


def _colmap_camera(cam) -> tuple:
    """``(model, width, height, params)`` in COLMAP's convention (principal point +0.5)."""
    K, d = np.asarray(cam["K"], float), list(cam["dist"]) + [0.0] * 8
    base = [K[0, 0], K[1, 1], K[0, 2] + 0.5, K[1, 2] + 0.5]
    if _projection(cam) == "fisheye":
        return "OPENCV_FISHEYE", cam["width"], cam["height"], tuple(base + d[:4])
    if any(d[4:8]):
        return "FULL_OPENCV", cam["width"], cam["height"], tuple(base + d[:8])
    return "OPENCV", cam["width"], cam["height"], tuple(base + d[:4])


def colmap_text(records: list[dict]) -> dict:
    """``cameras.txt``, ``images.txt`` and ``points3D.txt`` (text model, no 2D/3D points).

    One camera per distinct set of intrinsics, numbered in frame order;
    image names are relative to the dataset's ``frames/`` folder.
    """
    cameras, cam_lines, img_lines = {}, [], []
    for image_id, r in enumerate(records, start=1):
        cam = _colmap_camera(r["camera"])
        key = (r.get("rig_camera"), cam)  # a rig's cameras stay apart even with equal intrinsics
        if key not in cameras:
            cameras[key] = len(cameras) + 1
            cam_lines.append(" ".join([str(cameras[key]), cam[0], str(cam[1]), str(cam[2])] + [repr(float(p)) for p in cam[3]]))
        cam = key
        q = rotation_to_quaternion(r["camera"]["R"])
        t = np.asarray(r["camera"]["t"], float)
        name = Path(_image_name(r)).relative_to("frames").as_posix()
        img_lines.append(" ".join([str(image_id)] + [repr(float(v)) for v in (*q, *t)] + [str(cameras[cam]), name]))
        img_lines.append("")  # no 2D points
    return {
        "cameras.txt": "# Camera list with one line of data per camera:\n#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n"
                       f"# Number of cameras: {len(cameras)}\n" + "".join(line + "\n" for line in cam_lines),
        "images.txt": "# Image list with two lines of data per image:\n#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME\n"
                      "#   POINTS2D[] as (X, Y, POINT3D_ID)\n"
                      f"# Number of images: {len(records)}, mean observations per image: 0\n" + "".join(line + "\n" for line in img_lines),
        "points3D.txt": "# 3D point list with one line of data per point:\n#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)\n"
                        "# Number of points: 0, mean track length: 0\n",
    }


def scene_camera_json(records: list[dict]) -> dict:
    """BOP's ``scene_camera.json``: per frame index, K, world-to-camera R and t (t in mm), depth scale."""
    return {str(r["frame_index"]): {"cam_K": np.asarray(r["camera"]["K"], float).ravel().tolist(),
                                    "cam_R_w2c": np.asarray(r["camera"]["R"], float).ravel().tolist(),
                                    "cam_t_w2c": (np.asarray(r["camera"]["t"], float) * 1000.0).tolist(),
                                    "depth_scale": DEPTH_SCALE_MM}
            for r in records}


def _write_if_changed(path: Path, text: str) -> bool:
    if path.is_file() and path.read_bytes() == text.encode("utf-8"):
        return False
    write_text(path, text)
    return True


def _json_text(data) -> str:
    return json.dumps(data, indent=2) + "\n"


def _known(scene) -> list:
    """``(name, instance id, asset file or None)`` of the scene's objects (:func:`render.labels.bop.obj_ids`)."""
    return [(obj.name, iid, obj.file if obj.shape == "asset" else None) for iid, obj in enumerate(scene.objects, start=1)] if scene else []


def _write_labels(root: Path, views: list[dict], suffix: str, scene=None) -> list[str]:
    """BOP's ``scene_gt.json`` and ``scene_gt_info.json`` and COCO's ``coco_instances.json`` of one camera's views.

    They are made from the object labels of the frames' JSON: without the
    JSON (``outputs.metadata = false``) they are not written.
    """
    from PIL import Image

    from ..labels import bop, coco

    if any("json" not in v["files"] for v in views):
        return []
    blocks, valid, images = {}, {}, []
    for v in views:
        block = json.loads((root / v["files"]["json"]["path"]).read_text("utf-8")).get("objects")
        if block is None or any("mask_amodal_rle" not in o for o in block.values()):
            return [f"scene_gt{suffix}.json, scene_gt_info{suffix}.json and coco_instances{suffix}.json not written: "
                    "object labels need a scene in our TOML format (a Mitsuba XML scene's objects have no amodal masks)"]
        im_id = v["frame_index"]
        blocks[im_id] = block
        valid[im_id] = bop.valid_counts(block, np.asarray(Image.open(root / v["files"]["depth"]["path"])))
        images.append({"id": im_id, "file_name": _image_name(v), "width": v["camera"]["width"], "height": v["camera"]["height"], "objects": block})
    _write_if_changed(root / f"scene_gt{suffix}.json", _json_text(bop.scene_gt(blocks, _known(scene))))
    _write_if_changed(root / f"scene_gt_info{suffix}.json", _json_text(bop.scene_gt_info(blocks, valid)))
    _write_if_changed(root / f"coco_instances{suffix}.json", _json_text(coco.coco_instances(images)))
    return []


def _write_models(root: Path, records: list[dict], scene, unmodelled=()) -> list[str]:
    """BOP's ``models/obj_<id>.ply`` and ``models/models_info.json`` of the scene's polygonal objects."""
    from ..labels import bop, geometry

    varied = {key[len("scene.objects."):-len(".scale")] for r in records for key in r.get("sampled", {})
              if key.startswith("scene.objects.") and key.endswith(".scale")} | set(unmodelled)
    info = {}
    ids = bop.obj_ids(_known(scene))
    for obj in scene.objects:
        obj_id = ids[obj.name]
        if obj.shape in geometry.POLYGONAL and obj.name not in varied and str(obj_id) not in info:  # one model per asset file
            mesh = bop.model_mm(geometry.model_mesh(obj))
            _write_if_changed(root / "models" / f"obj_{obj_id:06d}.ply", bop.model_ply(mesh).decode("ascii"))
            info[str(obj_id)] = bop.model_info(mesh)
    if info:
        _write_if_changed(root / "models" / "models_info.json", _json_text(info))
    skipped = sorted(varied & {o.name for o in scene.objects if o.shape in geometry.POLYGONAL})
    return [f"models/: no model of {', '.join(skipped)}: its scale varies between frames, and a BOP model is one shape"] if skipped else []


def write_exports(root: Path, records: list[dict], scene=None, unmodelled=()) -> list[str]:
    """Write ``transforms.json``, ``colmap/*.txt``, BOP's and COCO's files for ``records``.

    Parameters
    ----------
    root : pathlib.Path
        The dataset folder.
    records : list of dict
        Manifest records of the finished frames, in frame order.
    scene : render.scene.description.Scene, optional
        The dataset's scene (its first frame's, with a placement's pool of
        every asset file it may place): BOP's ``models/`` of its polygonal
        objects and the ``obj_id`` of each asset file (:mod:`render.labels.bop`).
    unmodelled : iterable of str
        Objects of ``scene`` that get no model (a placed group's files drawn at a range of scales).

    Returns
    -------
    list of str
        Notes for the summary (formats that cannot describe these cameras).
    """
    root = Path(root)
    if not records:
        return []
    notes = _write_models(root, records, scene, unmodelled) if scene is not None else []
    records = [v for r in records for v in views(r)]  # a rig's frame is one image per camera
    for name in dict.fromkeys(r["rig_camera"] for r in records):  # BOP: one scene per camera
        mine = [r for r in records if r["rig_camera"] == name]
        _write_if_changed(root / (f"scene_camera_{name}.json" if name else "scene_camera.json"), _json_text(scene_camera_json(mine)))
        notes += _write_labels(root, mine, f"_{name}" if name else "", scene)
    cams = [r["camera"] for r in records]
    if any(c["model"] == "orthographic" or np.asarray(c["K"])[0][1] != 0 for c in cams):
        return ["transforms.json and colmap/ not written: nerfstudio and COLMAP have no skew and no orthographic camera"] + notes
    _write_if_changed(root / "transforms.json", _json_text(transforms_json(records)))
    if any(c["model"] == "equirectangular" for c in cams):
        return ["colmap/ not written: COLMAP has no equirectangular camera model (transforms.json is nerfstudio's EQUIRECTANGULAR)"] + notes
    for name, text in colmap_text(records).items():
        _write_if_changed(root / "colmap" / name, text)
    return notes
