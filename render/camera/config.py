"""The ``[camera]`` keys: model, size, intrinsics, pose, lens, distortion, motion.

Which combinations are allowed (one set of intrinsics, one pose, optics that
can form an image) is checked where the camera is derived,
:func:`render.camera.model.camera_from_config`.
"""

from __future__ import annotations

from typing import Annotated, Literal, Optional

from pydantic import Field

from ..validation import MAX_SIDE_PX, Mat3, PositiveFloat, Strict, Vec3


class LensCfg(Strict):
    """``[camera.lens]``: the thin lens, a real lens's prescription, and diffraction (any model).

    Which keys each model needs is checked in :func:`render.camera.model.camera_from_config`.
    """

    f_number: Optional[PositiveFloat] = None
    focus_distance_m: Optional[PositiveFloat] = None
    focal_length_mm: Optional[PositiveFloat] = None
    #: model = "lens": a .zmx, pbrt .dat or ISETCam .json file (relative to the config's folder)
    prescription: Optional[str] = None
    #: model = "lens": the coating of the air-glass surfaces the prescription does not coat (default "none": bare glass)
    coatings: Optional[Literal["none", "single", "multi"]] = None
    #: model = "lens": false makes every surface transmit 1 (geometric photometry, no Fresnel reflection; default true)
    fresnel: Optional[bool] = None
    #: model = "lens": the ghost pass (point and spot lights' images and ghosts through the lens, docs/lenses.md; default false)
    ghosts: Optional[bool] = None
    #: model = "lens" with ghosts: rays per light and path (default 262144)
    ghost_rays: Optional[Annotated[int, Field(ge=1, le=1 << 24)]] = None
    #: convolve each channel with the aperture's diffraction PSF in the sensor stage
    diffraction: bool = False
    #: model = "lens", with diffraction: "airy" (one Airy kernel at the working f-number, the default) or "field"
    #: (each part of the image the diffraction of the exit pupil it sees: render.sensor.field_psf)
    diffraction_psf: Optional[Literal["airy", "field"]] = None
    #: with diffraction_psf = "field": tiles across and down, kernels at their corners (default [6, 4])
    psf_tiles: Optional[Annotated[list[Annotated[int, Field(ge=1, le=64)]], Field(min_length=2, max_length=2)]] = None


class DistortionCfg(Strict):
    """OpenCV's coefficients; for ``model = "fisheye"`` ``k1..k4`` are ``cv2.fisheye``'s and the rest must be 0."""

    k1: float = 0.0
    k2: float = 0.0
    p1: float = 0.0
    p2: float = 0.0
    k3: float = 0.0
    k4: float = 0.0
    k5: float = 0.0
    k6: float = 0.0


class MotionCfg(Strict):
    linear_velocity_mps: Vec3 = [0.0, 0.0, 0.0]
    angular_velocity_dps: Vec3 = [0.0, 0.0, 0.0]


class CameraCfg(Strict):
    model: Literal["pinhole", "thin_lens", "orthographic", "fisheye", "equirectangular", "lens"] = "pinhole"
    width: Annotated[int, Field(ge=1, le=MAX_SIDE_PX)] = 640
    height: Annotated[int, Field(ge=1, le=MAX_SIDE_PX)] = 480
    # intrinsics, one of three groups (see render.camera.intrinsics)
    fx: Optional[PositiveFloat] = None
    fy: Optional[PositiveFloat] = None
    cx: Optional[float] = None
    cy: Optional[float] = None
    skew: float = 0.0
    focal_length_mm: Optional[PositiveFloat] = None
    sensor_width_mm: Optional[PositiveFloat] = None
    fov_deg: Optional[Annotated[float, Field(gt=0, lt=180)]] = None
    #: orthographic only: metres on the object per pixel (square pixels)
    metres_per_pixel: Optional[PositiveFloat] = None
    #: fisheye only: full angle of the image circle (default 180; rays beyond half of it are black)
    image_circle_deg: Optional[Annotated[float, Field(gt=0, le=360)]] = None
    # extrinsics: position + look_at [+ up]  or  R + t (world -> camera, OpenCV)
    position: Optional[Vec3] = None
    look_at: Optional[Vec3] = None
    up: Optional[Vec3] = None
    R: Optional[Mat3] = None
    t: Optional[Vec3] = None
    lens: Optional[LensCfg] = None
    distortion: DistortionCfg = DistortionCfg()
    motion: Optional[MotionCfg] = None
    #: take size, intrinsics, pose, sampler and spp from the Mitsuba XML scene's
    #: perspective <sensor> (render.scene.mitsuba_xml.sensor_camera; docs/scene.md)
    from_scene: bool = False
