"""The camera a frame is rendered with, derived from the ``[camera]`` config.

Intrinsics come from one of three groups of keys:

* ``fx`` [, ``fy``, ``cx``, ``cy``, ``skew``]: taken as they are (``fy``
  defaults to ``fx``, the principal point to the image centre
  ``((W-1)/2, (H-1)/2)``);
* ``focal_length_mm`` + ``sensor_width_mm`` (or ``[sensor] pixel_pitch_um``):
  square pixels of pitch ``p``; ``fx = f / p`` for a pinhole, and for a thin
  lens ``fx = s_i / p`` with ``s_i = f s_o / (s_o - f)``, the magnification a
  focused lens really has;
* ``fov_deg``: horizontal field of view across the full width,
  ``fx = (W/2) / tan(fov/2)``.

Orthographic cameras take ``metres_per_pixel`` instead; their ``K`` is the
affine ``[[1/m, 0, cx], [0, 1/m, cy], [0, 0, 1]]`` (``u = X/m + cx``).

A fisheye (``cv2.fisheye``) takes ``fx`` [...] or ``focal_length_mm`` + a
sensor (``fx = f / p``: the equidistant image radius ``r = f theta`` when
``k1..k4`` are 0), ``[camera.distortion] k1 k2 k3 k4`` and
``image_circle_deg``. An equirectangular camera takes no intrinsics: its
``K`` maps longitude and latitude onto the image
(:mod:`render.camera.projection`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import KeyedError
from ..validation import MAX_PIXELS
from . import thin_lens
from .distortion import fisheye_fold_deg, fisheye_inverse_error_px, fisheye_theta, fisheye_theta_d, inverse_error_px, is_identity
from .extrinsics import camera_centre, check_rotation, look_at
from .projection import project_points, world_to_camera

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

#: the inverse distortion must reproduce every pixel to this accuracy
MAX_UNDISTORT_ERROR_PX = 1e-3
#: full angle of a fisheye's image circle when camera.image_circle_deg is not given
DEFAULT_IMAGE_CIRCLE_DEG = 180.0
#: the intrinsics keys, each refused by the equirectangular model
_INTRINSICS_KEYS = ("fx", "fy", "cx", "cy", "skew", "focal_length_mm", "sensor_width_mm", "fov_deg", "metres_per_pixel")


@dataclass
class CameraModel:
    """Everything the renderer and the metadata need to know of the camera.

    Attributes
    ----------
    model : {"pinhole", "thin_lens", "orthographic", "fisheye", "equirectangular"}
    width, height : int
        Pixels.
    K : (3, 3) ndarray
        Intrinsics in pixels (OpenCV); for a thin lens the focused one; for
        the equirectangular model the map of (longitude, latitude) to pixels.
    dist : ndarray
        ``(k1, k2, p1, p2, k3, k4, k5, k6)``; fisheye: ``(k1, k2, k3, k4)``
        (``cv2.fisheye``'s ``D``); equirectangular: empty.
    R, t : (3, 3), (3,) ndarray
        World to camera, OpenCV axes, metres.
    focal_length_m, f_number, focus_distance_m : float or None
        Lens; ``None`` where not given.
    metres_per_pixel : float or None
        Orthographic scale.
    pixel_pitch_m : float or None
        Known when intrinsics came from a physical focal length and sensor.
    intrinsics : {"fx", "focal_length_mm", "fov_deg", "metres_per_pixel"}
        The config keys K came from: with ``focal_length_mm`` a thin lens's
        ``fx = s_i / pitch`` follows its focus (:meth:`with_lens`).
    linear_velocity_mps, angular_velocity_radps : (3,) ndarray
        Constant camera motion during the frame, world frame.
    image_circle_deg : float or None
        Fisheye: full angle of the image circle (rays beyond half of it are
        black); ``None`` for the other models.
    """

    model: str
    width: int
    height: int
    K: np.ndarray
    dist: np.ndarray
    R: np.ndarray
    t: np.ndarray
    focal_length_m: float | None = None
    f_number: float | None = None
    focus_distance_m: float | None = None
    metres_per_pixel: float | None = None
    pixel_pitch_m: float | None = None
    intrinsics: str = "fx"
    linear_velocity_mps: np.ndarray = field(default_factory=lambda: np.zeros(3))
    angular_velocity_radps: np.ndarray = field(default_factory=lambda: np.zeros(3))
    image_circle_deg: float | None = None
    lens_system: Any = None
    lens_fit: Any = None
    #: model = "lens": per surface, None or its thin films (render.camera.lens.coatings.surface_films)
    lens_films: Any = None
    #: model = "lens": rays per light and path of the ghost pass (render.engine.ghosts); 0: no ghost pass
    ghost_rays: int = 0
    #: model = "lens" with camera.lens.diffraction_psf = "field": tiles (across, down) of the field-varying PSF
    diffraction_tiles: tuple | None = None

    @property
    def fx(self) -> float:
        return float(self.K[0, 0])

    @property
    def fy(self) -> float:
        return float(self.K[1, 1])

    @property
    def centre(self) -> np.ndarray:
        """Camera centre in world coordinates (metres)."""
        return camera_centre(self.R, self.t)

    @property
    def aperture_diameter_m(self) -> float:
        """``f / N`` for a thin lens, 0 otherwise."""
        if self.model != "thin_lens":
            return 0.0
        return thin_lens.aperture_diameter(self.focal_length_m, self.f_number)

    @property
    def has_distortion(self) -> bool:
        """The ray generator must invert ``dist`` (a real lens's ``dist`` is only its OpenCV fit)."""
        return self.model != "lens" and not is_identity(self.dist)

    @property
    def image_circle_radius(self) -> float:
        """Fisheye: ``theta_d`` at half the image circle (normalised radius); ``inf`` for the other models."""
        if self.model != "fisheye":
            return math.inf
        return float(fisheye_theta_d(math.radians(self.image_circle_deg) / 2.0, self.dist))

    @property
    def has_motion(self) -> bool:
        return bool(np.any(self.linear_velocity_mps) or np.any(self.angular_velocity_radps))

    def with_lens(self, f_number: float | None = None, focus_distance_m: float | None = None) -> "CameraModel":
        """The same thin-lens camera with another f-number or focus distance.

        With intrinsics from ``focal_length_mm`` and a sensor the image
        distance, and so ``fx = fy = s_i / pitch``, follows the focus (focus
        breathing); intrinsics given in pixels stay as they are.

        Raises
        ------
        KeyedError
            ``camera.lens.*`` for a camera without a lens or optics that
            cannot form an image.
        """
        if self.model != "thin_lens":
            raise KeyedError("camera.lens", f"only the thin_lens model has a lens (model is {self.model!r})")
        N = self.f_number if f_number is None else float(f_number)
        s_o = self.focus_distance_m if focus_distance_m is None else float(focus_distance_m)
        f = self.focal_length_m
        if not N > 0:
            raise KeyedError("camera.lens.f_number", f"must be > 0 (got {N})")
        if not s_o > f:
            raise KeyedError("camera.lens.focus_distance_m", f"must be beyond the focal length {f * 1e3:g} mm (got {s_o} m): nothing can be in focus")
        K = self.K.copy()
        if self.intrinsics == "focal_length_mm":
            K[0, 0] = K[1, 1] = thin_lens.image_distance(f, s_o) / self.pixel_pitch_m
        return replace(self, K=K, f_number=N, focus_distance_m=s_o)

    def project(self, points_w: ArrayLike) -> np.ndarray:
        """Pixels ``(u, v)`` of world points through the full model (at the frame's start), shape (N, 2).

        A real lens projects through its chief rays
        (:meth:`render.camera.lens.system.LensSystem.project`), not through
        the fitted ``K`` and ``dist``.
        """
        if self.model == "lens":
            return self.lens_system.project(world_to_camera(np.atleast_2d(points_w), self.R, self.t))
        return project_points(np.atleast_2d(points_w), self.R, self.t, self.K, self.dist if self.has_distortion else None, self.model)

    def depth(self, points_w: ArrayLike) -> np.ndarray:
        """What the Z channel holds for world points, shape (N,): camera-frame z (metres).

        Equirectangular: the distance from the camera centre (there is no
        image plane, docs/ground_truth.md).
        """
        pc = world_to_camera(np.atleast_2d(points_w), self.R, self.t)
        if self.model == "equirectangular":
            return np.linalg.norm(pc, axis=1)
        return pc[:, 2]

    def fov_deg(self) -> tuple[float, float]:
        """Horizontal and vertical field of view across the pixel edges (degrees, undistorted).

        Fisheye: the angles seen at the ends of the image's centre row and
        column, each at most half the image circle. Equirectangular: 360 x 180.
        """
        if self.model == "lens":  # the chief rays at the image edges
            return self.lens_system.fov_deg()
        fx, cx, fy, cy = self.K[0, 0], self.K[0, 2], self.K[1, 1], self.K[1, 2]
        if self.model == "equirectangular":
            return 360.0, 180.0
        if self.model == "fisheye":
            half = math.radians(self.image_circle_deg) / 2.0

            def angle(rd: float) -> float:
                return half if rd >= self.image_circle_radius else float(fisheye_theta(rd, self.dist))

            h = angle((cx + 0.5) / fx) + angle((self.width - 0.5 - cx) / fx)
            v = angle((cy + 0.5) / fy) + angle((self.height - 0.5 - cy) / fy)
            return math.degrees(h), math.degrees(v)
        h = math.atan((cx + 0.5) / fx) + math.atan((self.width - 0.5 - cx) / fx)
        v = math.atan((cy + 0.5) / fy) + math.atan((self.height - 0.5 - cy) / fy)
        return math.degrees(h), math.degrees(v)

    def dist_opencv(self) -> list[float]:
        """Coefficients in OpenCV order: 5 of them, or 8 with rational terms.

        Fisheye: ``cv2.fisheye``'s 4 ``(k1, k2, k3, k4)``; equirectangular: none.
        """
        if self.model in ("fisheye", "equirectangular") or self.model == "lens" and self.lens_fit.model == "fisheye":
            return [float(c) for c in self.dist]
        n = 8 if np.any(self.dist[5:]) else 5
        return [float(c) for c in self.dist[:n]]

    def lens_json(self) -> dict | None:
        if self.model == "lens":
            from .lens.metadata import lens_json

            return lens_json(self.lens_system, self.lens_fit)
        if self.model != "thin_lens":
            return None
        f, N, s_o = self.focal_length_m, self.f_number, self.focus_distance_m
        return {
            "focal_length_mm": f * 1e3,
            "f_number": N,
            "focus_distance_m": s_o,
            "aperture_diameter_mm": self.aperture_diameter_m * 1e3,
            "image_distance_mm": thin_lens.image_distance(f, s_o) * 1e3,
        }

    def to_json(self) -> dict:
        out = {
            "model": self.model,
            "width": self.width,
            "height": self.height,
            "K": self.K.tolist(),
            "dist": self.dist_opencv(),
            "R": self.R.tolist(),
            "t": self.t.tolist(),
            "lens": self.lens_json(),
        }
        if self.metres_per_pixel is not None:
            out["metres_per_pixel"] = self.metres_per_pixel
        if self.image_circle_deg is not None:
            out["image_circle_deg"] = self.image_circle_deg
        if self.has_motion:
            out["motion"] = {
                "linear_velocity_mps": self.linear_velocity_mps.tolist(),
                "angular_velocity_dps": np.degrees(self.angular_velocity_radps).tolist(),
            }
        return out


def _diffraction_only(cam):
    """Check the ``[camera.lens]`` of a model without a lens: it may hold only ``diffraction``.

    Such a camera's f-number, for the camera equation and for diffraction
    alike, is ``sensor.f_number`` (:func:`render.sensor.photometry.photometric_f_number`);
    an equirectangular camera has no aperture at all.
    """
    lens = cam.lens
    if cam.model == "equirectangular":
        if lens.diffraction:
            raise KeyedError("camera.lens.diffraction", "an equirectangular camera has no aperture to diffract at (a 360 camera stitches the images of several lenses)")
        raise KeyedError("camera.lens", f"only the thin_lens model has a lens (model is {cam.model!r})")
    given = [key for key in ("f_number", "focus_distance_m", "focal_length_mm", "prescription", "coatings", "fresnel", "ghosts", "ghost_rays",
                             "diffraction_psf", "psf_tiles")
             if getattr(lens, key) is not None]
    if given:
        raise KeyedError("camera.lens", f"a {cam.model} camera's [camera.lens] holds only diffraction, not {', '.join(given)} (only the thin_lens "
                         "and lens models have a lens): its f-number is sensor.f_number, for the camera equation and diffraction alike")


def _lens(cam):
    """Focal length (m), f-number and focus distance of a thin-lens config."""
    if cam.model != "thin_lens":
        if cam.lens is not None:
            _diffraction_only(cam)
        return None, None, None
    if cam.lens is None:
        raise KeyedError("camera.lens", "a thin_lens camera needs [camera.lens] with f_number and focus_distance_m")
    for key in ("f_number", "focus_distance_m"):
        if getattr(cam.lens, key) is None:
            raise KeyedError(f"camera.lens.{key}", "required for a thin lens")
    for key in ("prescription", "coatings", "fresnel", "ghosts", "ghost_rays", "diffraction_psf", "psf_tiles"):
        if getattr(cam.lens, key) is not None:
            raise KeyedError(f"camera.lens.{key}", f'{"a prescription" if key == "prescription" else key} is for model = "lens" (model is \'thin_lens\')')
    f_mm = cam.lens.focal_length_mm
    if f_mm is not None and cam.focal_length_mm is not None and abs(f_mm - cam.focal_length_mm) > 1e-9 * f_mm:
        raise KeyedError("camera.lens.focal_length_mm", f"disagrees with camera.focal_length_mm ({f_mm} vs {cam.focal_length_mm})")
    f_mm = f_mm if f_mm is not None else cam.focal_length_mm
    if f_mm is None:
        raise KeyedError("camera.lens.focal_length_mm", "required for a thin lens (the aperture diameter is f / N)")
    f = f_mm * 1e-3
    s_o = cam.lens.focus_distance_m
    if not math.isfinite(f / cam.lens.f_number):
        raise KeyedError("camera.lens.f_number", f"gives an infinite aperture f / N (got {cam.lens.f_number})")
    if s_o <= f:
        raise KeyedError("camera.lens.focus_distance_m", f"must be beyond the focal length {f_mm} mm (got {s_o} m): nothing can be in focus")
    return f, cam.lens.f_number, s_o


def _intrinsics(cam, sensor, f, s_o):
    """K (3x3), the pixel pitch (m, or None) and the intrinsics group the config gave."""
    W, H = cam.width, cam.height
    groups = [g for g, present in (
        ("fx", cam.fx is not None),
        ("focal_length_mm", cam.focal_length_mm is not None and cam.model != "thin_lens" or cam.sensor_width_mm is not None),
        ("fov_deg", cam.fov_deg is not None),
        ("metres_per_pixel", cam.metres_per_pixel is not None),
    ) if present]
    if cam.model == "equirectangular":
        given = [k for k in _INTRINSICS_KEYS if (cam.skew != 0.0 if k == "skew" else getattr(cam, k) is not None)]
        if given:
            raise KeyedError(f"camera.{given[0]}", "an equirectangular camera takes no intrinsics: longitude spans the width and latitude the height, so K follows from width and height")
        K = np.array([[W / (2.0 * math.pi), 0.0, (W - 1) / 2.0], [0.0, H / math.pi, (H - 1) / 2.0], [0.0, 0.0, 1.0]])
        return K, None, "image_size"
    if cam.fy is not None and cam.fx is None:
        raise KeyedError("camera.fy", "needs camera.fx")
    if cam.model == "orthographic":
        if groups != ["metres_per_pixel"]:
            raise KeyedError("camera.metres_per_pixel", "an orthographic camera takes metres_per_pixel (and optionally cx, cy) instead of fx, focal length or fov")
        m = cam.metres_per_pixel
        fx = fy = 1.0 / m
        skew, pitch = 0.0, None
    else:
        if "metres_per_pixel" in groups:
            raise KeyedError("camera.metres_per_pixel", "only for the orthographic model")
        if not groups and cam.model == "thin_lens" and (cam.focal_length_mm is not None or f is not None):
            groups = ["focal_length_mm"]
        if cam.model == "fisheye" and "fov_deg" in groups:
            raise KeyedError("camera.fov_deg", "a fisheye's field of view is camera.image_circle_deg: give its focal length as fx [fy cx cy skew] or focal_length_mm + sensor_width_mm")
        one_set = "give exactly one set of intrinsics: fx [fy cx cy skew], focal_length_mm + sensor_width_mm, or fov_deg"
        if not groups:
            raise KeyedError("camera", f"{one_set} (got none)")
        if len(groups) > 1:
            first, *rest = [_group_key(cam, g) for g in groups]
            raise KeyedError(rest[0], f"conflicts with {first}: {one_set}")
        skew, pitch = cam.skew, None
        if groups == ["fx"]:
            fx = cam.fx
            fy = cam.fy if cam.fy is not None else fx
        elif groups == ["fov_deg"]:
            fx = fy = (W / 2.0) / math.tan(math.radians(cam.fov_deg) / 2.0)
        else:
            f_mm = cam.focal_length_mm if cam.focal_length_mm is not None else (f * 1e3 if f else None)
            if f_mm is None:
                raise KeyedError("camera.focal_length_mm", "required with camera.sensor_width_mm")
            pitch = _pixel_pitch_m(cam, sensor, "required with camera.focal_length_mm (or give [sensor] pixel_pitch_um)")
            image_dist = thin_lens.image_distance(f_mm * 1e-3, s_o) if cam.model == "thin_lens" else f_mm * 1e-3
            fx = fy = image_dist / pitch
    cx = cam.cx if cam.cx is not None else (W - 1) / 2.0
    cy = cam.cy if cam.cy is not None else (H - 1) / 2.0
    K = np.array([[fx, skew, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
    if not np.all(np.isfinite(K)):  # e.g. fov_deg = 1e-300 or metres_per_pixel = 1e-310
        raise KeyedError(_group_key(cam, groups[0]), f"gives a focal length that overflows ({fx:g} x {fy:g} px)")
    return K, pitch, groups[0]


def _group_key(cam, group):
    """The dotted key that names an intrinsics group in messages."""
    if group == "focal_length_mm" and cam.sensor_width_mm is not None:
        return "camera.sensor_width_mm" if cam.focal_length_mm is None else "camera.focal_length_mm"
    return f"camera.{group}"


def _pixel_pitch_m(cam, sensor, missing: str) -> float:
    """Pixel pitch (m) from ``camera.sensor_width_mm`` or ``[sensor] pixel_pitch_um`` (which must agree when both are given).

    Raises
    ------
    KeyedError
        ``missing`` (the message) when neither is given; a disagreement; a pitch below the wavelength of light.
    """
    pitch_sensor = sensor.pixel_pitch_um * 1e-6 if sensor is not None else None
    if cam.sensor_width_mm is not None:
        pitch = cam.sensor_width_mm * 1e-3 / cam.width
        if pitch_sensor is not None and abs(pitch - pitch_sensor) > 1e-3 * pitch_sensor:
            raise KeyedError("camera.sensor_width_mm", f"disagrees with sensor.pixel_pitch_um x width ({cam.sensor_width_mm} mm vs {pitch_sensor * cam.width * 1e3:.6g} mm)")
    elif pitch_sensor is not None:
        pitch = pitch_sensor
    else:
        raise KeyedError("camera.sensor_width_mm", missing)
    if pitch < 1e-7:
        raise KeyedError("camera.sensor_width_mm" if cam.sensor_width_mm is not None else "sensor.pixel_pitch_um", f"gives a pixel pitch of {pitch * 1e6:.3g} um, below the wavelength of light")
    return pitch


def _extrinsics(cam):
    has_la = cam.position is not None or cam.look_at is not None or cam.up is not None
    has_rt = cam.R is not None or cam.t is not None
    if has_la and has_rt:
        other = next(f"camera.{k}" for k in ("position", "look_at", "up") if getattr(cam, k) is not None)
        raise KeyedError("camera.R" if cam.R is not None else "camera.t", f"conflicts with {other}: give either position + look_at [+ up] or R + t, not both")
    if has_rt:
        if cam.R is None or cam.t is None:
            raise KeyedError("camera.R" if cam.R is None else "camera.t", "R and t go together")
        check_rotation(cam.R)
        return np.array(cam.R, float), np.array(cam.t, float)
    if cam.position is None or cam.look_at is None:
        raise KeyedError("camera.position" if cam.position is None else "camera.look_at", "required: the pose is position + look_at [+ up] or R + t")
    up = np.asarray(cam.up if cam.up is not None else (0.0, 1.0, 0.0), float)
    if np.any(up):
        up = up / np.abs(up).max()  # same direction; a huge up must not overflow the cross product
    R, t = look_at(cam.position, cam.look_at, up)
    if not (np.all(np.isfinite(R)) and np.all(np.isfinite(t))):  # coordinates near the float limit
        raise KeyedError("camera.position", "too far from the origin or from camera.look_at: the pose overflows")
    return R, t


def camera_from_config(cfg: Any) -> CameraModel:
    """Derive the :class:`CameraModel` of a validated :class:`render.config.Config`.

    Raises
    ------
    KeyedError
        For impossible or ambiguous optics, naming the dotted key.
    """
    cam = cfg.camera
    if cam.width * cam.height > MAX_PIXELS:
        raise KeyedError("camera.width", f"{cam.width} x {cam.height} is over {MAX_PIXELS / 1e6:g} Mpixel")
    if cam.model == "lens":
        return _real_lens_camera(cfg)
    f, N, s_o = _lens(cam)
    # values near the float limit may overflow on the way; the results are checked
    # for finiteness, so numpy's warnings would only add lines to the error output
    with np.errstate(over="ignore", invalid="ignore"):
        K, pitch, group = _intrinsics(cam, cfg.sensor, f, s_o)
        R, t = _extrinsics(cam)
    d = cam.distortion
    dist = np.array([d.k1, d.k2, d.p1, d.p2, d.k3, d.k4, d.k5, d.k6], float)
    circle = None
    if cam.image_circle_deg is not None and cam.model != "fisheye":
        raise KeyedError("camera.image_circle_deg", f"only for the fisheye model (model is {cam.model!r})")
    if cam.model == "fisheye":
        dist, circle = _fisheye(cam, K)
    elif cam.model == "equirectangular":
        if not is_identity(dist):
            raise KeyedError("camera.distortion", "an equirectangular camera has no lens distortion")
        dist = np.zeros(0)
    elif not is_identity(dist):
        if cam.model == "orthographic":
            raise KeyedError("camera.distortion", "lens distortion applies to perspective cameras only")
        # a grid of at most ~512 points across (edges always included) keeps this check
        # under a second for the largest images; the distortion is smooth between them
        err = inverse_error_px(K, dist, cam.width, cam.height, step_px=max(4.0, max(cam.width, cam.height) / 512))
        if not err <= MAX_UNDISTORT_ERROR_PX:
            raise KeyedError("camera.distortion", f"cannot be inverted over the image (round-trip error {err:.3g} px; the map folds over or does not converge)")
    lin = np.zeros(3)
    ang = np.zeros(3)
    if cam.motion is not None:
        lin = np.array(cam.motion.linear_velocity_mps, float)
        ang = np.radians(np.array(cam.motion.angular_velocity_dps, float))
    return CameraModel(
        model=cam.model, width=cam.width, height=cam.height, K=K, dist=dist, R=R, t=t,
        focal_length_m=f, f_number=N, focus_distance_m=s_o,
        metres_per_pixel=cam.metres_per_pixel, pixel_pitch_m=pitch, intrinsics=group,
        linear_velocity_mps=lin, angular_velocity_radps=ang, image_circle_deg=circle,
    )


#: [camera] keys a real lens refuses: its focal length and distortion come from the prescription
_NOT_FOR_A_REAL_LENS = ("fx", "fy", "focal_length_mm", "fov_deg", "metres_per_pixel", "image_circle_deg")


def _real_lens_camera(cfg) -> CameraModel:
    """The :class:`CameraModel` of ``model = "lens"``: a prescription traced in front of the sensor.

    ``K`` and ``dist`` are the OpenCV fit of the lens's chief rays
    (:mod:`render.camera.lens.fit`); the pixel pitch comes from
    ``camera.sensor_width_mm`` or ``[sensor] pixel_pitch_um``; ``cx, cy``
    (where the optical axis meets the sensor) default to the image centre.
    The prescription path was resolved by :func:`render.config.validate_frame`.

    Raises
    ------
    KeyedError
        For keys a real lens does not take and for optics it cannot form.
    render.errors.InputError
        For a prescription file that cannot be read or cannot form an image.
    """
    from .lens.coatings import surface_films
    from .lens.read import read_prescription
    from .lens.system import LensSystem

    cam = cfg.camera
    for key in _NOT_FOR_A_REAL_LENS:
        if getattr(cam, key) is not None:
            raise KeyedError(f"camera.{key}", "a real lens (model = 'lens') takes its focal length and field from camera.lens.prescription")
    if cam.skew != 0.0:
        raise KeyedError("camera.skew", "a real lens has square, unskewed pixels")
    d = cam.distortion
    if any(getattr(d, k) != 0.0 for k in ("k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6")):
        raise KeyedError("camera.distortion", "a real lens's distortion comes from its prescription (the JSON's camera.dist is its OpenCV fit)")
    lens = cam.lens
    if lens is None or lens.prescription is None:
        raise KeyedError("camera.lens.prescription", "required for model = 'lens' (a .zmx, pbrt .dat or ISETCam .json file)")
    for key in ("f_number", "focus_distance_m"):
        if getattr(lens, key) is None:
            raise KeyedError(f"camera.lens.{key}", "required for model = 'lens'")
    if lens.focal_length_mm is not None:
        raise KeyedError("camera.lens.focal_length_mm", "a real lens's focal length comes from its prescription")
    if lens.fresnel is False and lens.coatings is not None:
        raise KeyedError("camera.lens.coatings", "has no effect with camera.lens.fresnel = false (no surface reflects)")
    ghost_rays = _ghost_rays(cfg)
    tiles = _diffraction_tiles(cam)
    pitch_mm = _pixel_pitch_m(cam, cfg.sensor, "required for model = 'lens' (or give [sensor] pixel_pitch_um)") * 1e3
    system = LensSystem.build(read_prescription(lens.prescription), lens.f_number, lens.focus_distance_m, pitch_mm,
                              cam.width, cam.height, cam.cx, cam.cy)
    fit = system.opencv_fit
    films = surface_films(system.prescription, lens.coatings or "none", lens.fresnel is not False)
    R, t = _extrinsics(cam)
    lin, ang = np.zeros(3), np.zeros(3)
    if cam.motion is not None:
        lin = np.array(cam.motion.linear_velocity_mps, float)
        ang = np.radians(np.array(cam.motion.angular_velocity_dps, float))
    return CameraModel(
        model="lens", width=cam.width, height=cam.height, K=fit.K, dist=fit.dist, R=R, t=t,
        focal_length_m=system.first_order.efl_mm * 1e-3, f_number=float(lens.f_number), focus_distance_m=float(lens.focus_distance_m),
        pixel_pitch_m=pitch_mm * 1e-3, intrinsics="lens", linear_velocity_mps=lin, angular_velocity_radps=ang,
        lens_system=system, lens_fit=fit, lens_films=films, ghost_rays=ghost_rays, diffraction_tiles=tiles,
    )


#: rays per light and path of the ghost pass when camera.lens.ghost_rays does not say
DEFAULT_GHOST_RAYS = 1 << 18


def _ghost_rays(cfg) -> int:
    """``camera.lens.ghosts`` and ``ghost_rays`` of a real lens: the ghost pass's rays per light and path (0: off)."""
    lens = cfg.camera.lens
    if not lens.ghosts:
        if lens.ghost_rays is not None:
            raise KeyedError("camera.lens.ghost_rays", "has no effect without camera.lens.ghosts = true")
        return 0
    if lens.fresnel is False:
        raise KeyedError("camera.lens.ghosts", "needs Fresnel reflection (camera.lens.fresnel = false: no surface reflects)")
    if cfg.render.variant == "llvm_ad_spectral":
        raise KeyedError("camera.lens.ghosts", "the ghost pass renders in the RGB variants only (render.variant = \"llvm_ad_rgb\")")
    return int(lens.ghost_rays or DEFAULT_GHOST_RAYS)


#: tiles of the field-varying diffraction PSF when camera.lens.psf_tiles is not given (render.sensor.field_psf)
DEFAULT_PSF_TILES = (6, 4)


def _diffraction_tiles(cam) -> tuple | None:
    """``(across, down)`` of a real lens's field-varying diffraction PSF, or None for the single Airy kernel."""
    lens = cam.lens
    if lens.diffraction_psf != "field":
        if lens.psf_tiles is not None:
            raise KeyedError("camera.lens.psf_tiles", "applies to camera.lens.diffraction_psf = 'field'")
        return None
    if not lens.diffraction:
        raise KeyedError("camera.lens.diffraction_psf", "needs camera.lens.diffraction = true (it says which PSF the sensor stage applies)")
    tiles = tuple(lens.psf_tiles) if lens.psf_tiles is not None else DEFAULT_PSF_TILES
    if tiles[0] > cam.width - 1 or tiles[1] > cam.height - 1:
        raise KeyedError("camera.lens.psf_tiles", f"{list(tiles)} tiles need at least {tiles[0] + 1} x {tiles[1] + 1} pixels "
                         f"(the image is {cam.width} x {cam.height})")
    return tiles


def _fisheye(cam, K):
    """``cv2.fisheye``'s ``(k1, k2, k3, k4)`` and the image circle (degrees) of a fisheye config.

    Raises
    ------
    KeyedError
        ``camera.distortion.p1`` (``p2``, ``k5``, ``k6``): not fisheye
        coefficients; ``camera.distortion``: ``theta_d`` not monotonic inside
        the image circle, or its inverse not converging there.
    """
    d = cam.distortion
    for name in ("p1", "p2", "k5", "k6"):
        if getattr(d, name) != 0.0:
            raise KeyedError(f"camera.distortion.{name}", "the fisheye model (cv2.fisheye, Kannala-Brandt) has only k1, k2, k3, k4")
    dist = np.array([d.k1, d.k2, d.k3, d.k4], float)
    circle = float(cam.image_circle_deg) if cam.image_circle_deg is not None else DEFAULT_IMAGE_CIRCLE_DEG
    half = math.radians(circle) / 2.0
    fold = fisheye_fold_deg(dist, half)
    if fold is not None:
        raise KeyedError("camera.distortion", f"theta_d = theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6 + k4 theta^8) is not monotonic "
                         f"inside the image circle: it stops growing at theta = {fold:.4g} deg, inside half of camera.image_circle_deg = {circle:g}")
    err = fisheye_inverse_error_px(K, dist, half)
    if not err <= MAX_UNDISTORT_ERROR_PX:
        raise KeyedError("camera.distortion", f"cannot be inverted inside the image circle (round-trip error {err:.3g} px: Newton's method does not converge)")
    return dist, circle
