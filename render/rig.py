"""Multi-camera rigs: a body pose and named cameras fixed on it (OpenCV conventions).

``[rig]`` takes the body's pose as a camera does (``position``/``look_at``
[/``up``] or ``R``/``t``, world -> body) and two or more ``[[rig.cameras]]``,
each a full ``[camera]`` table plus ``name``, ``R_rig`` (default identity)
and ``t_rig`` (required): body -> this camera. Camera ``i``'s extrinsics are
``R_i = R_rig,i R_body``, ``t_i = R_rig,i t_body + t_rig,i``. A camera may
carry a ``sensor`` table of its own: its keys override the config's
``[sensor]`` for that camera.

The relative pose of camera ``i`` to the first is OpenCV's
``stereoCalibrate`` convention, ``X_i = R X_0 + T``:
``R = R_rig,i R_rig,0^T``, ``T = t_rig,i - R t_rig,0`` (independent of the body).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any, Optional

import numpy as np
from pydantic import Field, field_validator

from .camera.extrinsics import check_rotation, look_at
from .errors import KeyedError
from .validation import Mat3, Strict, Vec3

#: keys of a rig camera table that are not camera keys
RIG_KEYS = ("name", "R_rig", "t_rig", "sensor")
#: camera keys a rig camera must not have: its pose comes from the rig
POSE_KEYS = ("position", "look_at", "up", "R", "t")


class RigCfg(Strict):
    """``[rig]``: the body pose and the cameras (their camera keys are validated as ``[camera]`` tables)."""

    position: Optional[Vec3] = None
    look_at: Optional[Vec3] = None
    up: Optional[Vec3] = None
    R: Optional[Mat3] = None
    t: Optional[Vec3] = None
    cameras: list[dict[str, Any]] = Field(min_length=2, max_length=64)

    @field_validator("cameras")
    @classmethod
    def _tables(cls, v):
        for i, cam in enumerate(v):
            name = cam.get("name")
            if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9._-]{0,63}", name):
                raise KeyedError(f"[{i}].name", f"required: a plain folder name (letters, digits, '.', '_', '-'; got {name!r})")
            if name in [c.get("name") for c in v[:i]]:
                raise KeyedError(f"[{i}].name", f"{name!r} is used by an earlier rig camera too")
            if "t_rig" not in cam:
                raise KeyedError(f"[{i}].t_rig", "required: every rig camera's place on the rig body (R_rig defaults to identity)")
            for key in POSE_KEYS:
                if key in cam:
                    raise KeyedError(f"[{i}].{key}", "a rig camera's pose is R_rig, t_rig on the rig body; pose the body under [rig]")
        return v


@dataclass(frozen=True)
class RigCamera:
    """One camera of a rig: its name, its place on the body and its own frame config.

    Attributes
    ----------
    name : str
    R_rig : (3, 3) ndarray
    t_rig : (3,) ndarray
        Body -> camera (metres).
    loaded : render.config.LoadedConfig
        The camera's frame config: its own camera model (pose included), sensor and outputs.
    """

    name: str
    R_rig: np.ndarray
    t_rig: np.ndarray
    loaded: Any


def body_pose(rig: RigCfg) -> tuple[np.ndarray, np.ndarray]:
    """World -> body ``(R, t)`` of the rig body (keys named ``rig.*``).

    Raises
    ------
    KeyedError
    """
    has_la = any(v is not None for v in (rig.position, rig.look_at, rig.up))
    has_rt = rig.R is not None or rig.t is not None
    if has_la and has_rt:
        raise KeyedError("rig.R" if rig.R is not None else "rig.t", "give either position + look_at [+ up] or R + t, not both")
    if has_rt:
        if rig.R is None or rig.t is None:
            raise KeyedError("rig.R" if rig.R is None else "rig.t", "R and t go together")
        check_rotation(rig.R, key="rig.R")
        return np.array(rig.R, float), np.array(rig.t, float)
    if rig.position is None or rig.look_at is None:
        raise KeyedError("rig.position" if rig.position is None else "rig.look_at", "required: the body's pose is position + look_at [+ up] or R + t")
    return look_at(rig.position, rig.look_at, rig.up if rig.up is not None else (0.0, 1.0, 0.0), key="rig")


def mount(R_body: np.ndarray, t_body: np.ndarray, R_rig: np.ndarray, t_rig: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World -> camera of a camera at ``(R_rig, t_rig)`` on a body at ``(R_body, t_body)``."""
    return R_rig @ R_body, R_rig @ t_body + t_rig


def relative_pose(first: RigCamera, other: RigCamera) -> tuple[np.ndarray, np.ndarray]:
    """``(R, T)`` with ``X_other = R X_first + T`` (OpenCV's ``stereoCalibrate``)."""
    R = other.R_rig @ first.R_rig.T
    return R, other.t_rig - R @ first.t_rig


def rig_json(cameras: list[RigCamera]) -> dict:
    """What ``rig.json`` holds: every camera's intrinsics and place, poses relative to the first, and a pair's rectification."""
    out = {"cameras": {}, "relative_to": cameras[0].name, "relative": {}}
    for c in cameras:
        cam = c.loaded.camera
        out["cameras"][c.name] = {"model": cam.model, "width": cam.width, "height": cam.height, "K": cam.K.tolist(),
                                  "dist": cam.dist_opencv(), "R_rig": c.R_rig.tolist(), "t_rig": c.t_rig.tolist()}
    for c in cameras[1:]:
        R, T = relative_pose(cameras[0], c)
        out["relative"][c.name] = {"R": R.tolist(), "T": T.tolist()}
    if len(cameras) == 2 and all(c.loaded.camera.model in ("pinhole", "thin_lens") for c in cameras):
        out["stereo_rectify"] = stereo_rectify(cameras[0], cameras[1])
    return out


def stereo_rectify(left: RigCamera, right: RigCamera) -> dict:
    """``cv2.stereoRectify`` of a pair (``R1``, ``R2``, ``P1``, ``P2``, ``Q``), at the first camera's image size."""
    import cv2

    a, b = left.loaded.camera, right.loaded.camera
    R, T = relative_pose(left, right)
    R1, R2, P1, P2, Q, _, _ = cv2.stereoRectify(a.K, np.asarray(a.dist_opencv()), b.K, np.asarray(b.dist_opencv()),
                                                (a.width, a.height), R, T.reshape(3, 1), flags=cv2.CALIB_ZERO_DISPARITY, alpha=0)
    return {"R1": R1.tolist(), "R2": R2.tolist(), "P1": P1.tolist(), "P2": P2.tolist(), "Q": Q.tolist(),
            "flags": "CALIB_ZERO_DISPARITY", "alpha": 0}


def rectified_baseline(left: RigCamera, right: RigCamera) -> Optional[float]:
    """The baseline ``B`` (metres) of an already rectified pinhole pair, else ``None``.

    Rectified: both pinhole, no distortion, the same K, no relative rotation,
    and the second camera displaced along the first's x axis only
    (``T = (-B, 0, 0)``, the second to the right): then disparity = fx B / Z.
    """
    a, b = left.loaded.camera, right.loaded.camera
    if a.model != "pinhole" or b.model != "pinhole" or a.has_distortion or b.has_distortion:
        return None
    R, T = relative_pose(left, right)
    if not (np.allclose(a.K, b.K, rtol=0, atol=1e-12) and np.allclose(R, np.eye(3), atol=1e-12)
            and abs(T[1]) < 1e-12 and abs(T[2]) < 1e-12 and T[0] < 0):
        return None
    return float(-T[0])
