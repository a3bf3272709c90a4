"""Plan a depth-of-field sweep: targets, measuring windows, per-panel cameras and limits.

Plain numpy (no engine). A *target* is an emissive disk of the scene that
faces the camera: a disk parallel to the image plane images through the lens
centre to an exact circle of diameter ``2 r fx / z`` pixels, so its own size
can be taken out of the measured blur exactly (:mod:`render.dof.measure`).

Every panel of the sweep gets its own :class:`~render.camera.model.CameraModel`,
the config's camera with another lens
(:meth:`~render.camera.model.CameraModel.with_lens`): with intrinsics from
``focal_length_mm`` + ``sensor_width_mm`` the focused lens's ``fx = s_i / pitch``
changes with the focus distance (focus breathing), and predictions use each
panel's own ``fx``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..camera import thin_lens
from ..camera.model import CameraModel

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from ..config import LoadedConfig
    from .config import DofCfg

#: targets closer than this in the image (pixels, Chebyshev) cannot be measured apart
MIN_SPACING_PX = 6.0
#: the disk's normal must be this close to anti-parallel with the optical axis (1 - cos):
#: 1e-6 is a tilt of 1.4 mrad, an image ellipse 1e-6 off round
FACING_TOL = 1e-6
#: circle of confusion when the config gives none (pixels)
DEFAULT_COC_PX = 1.0


@dataclass(frozen=True)
class Target:
    """An emissive disk facing the camera.

    Attributes
    ----------
    name : str
        Scene object name.
    centre_w : (3,) ndarray
        Disk centre, world frame (metres).
    radius_m : float
        Disk radius (metres), scale included.
    radiance : tuple of float
        Emitted RGB radiance (W m^-2 sr^-1), for the display exposure.
    """

    name: str
    centre_w: np.ndarray
    radius_m: float
    radiance: tuple


@dataclass(frozen=True)
class Setting:
    """One lens setting of the sweep (a panel, or a frame of the focus pull).

    Attributes
    ----------
    index : int
        Frame index for the seeds (``SeedSequence([seed, index])``).
    f_number, focus_distance_m : float
    camera : CameraModel
        This setting's camera (its own ``fx``).
    coc_m, coc_px : float
        Circle of confusion on the sensor (metres) and in pixels.
    hyperfocal_m, near_m, far_m : float
        Hyperfocal distance and limits of acceptable sharpness (metres; ``far_m``
        is ``inf`` at or beyond the hyperfocal distance).
    """

    index: int
    f_number: float
    focus_distance_m: float
    camera: CameraModel
    coc_m: float
    coc_px: float
    hyperfocal_m: float
    near_m: float
    far_m: float

    def predicted_blur_px(self, depth_m: ArrayLike) -> np.ndarray | float:
        """Thin-lens blur-circle diameter ``(f/N) fx |1/z - 1/s_o|`` (pixels) at ``depth_m``."""
        cam = self.camera
        return thin_lens.blur_circle_px(depth_m, cam.aperture_diameter_m, cam.fx, self.focus_distance_m)


# ------------------------------------------------------------------ targets
def _candidates(dof, scene):
    """``(key, object)`` pairs: the named targets, or every emissive disk."""
    if dof.targets is None:
        return [("dof.targets", o) for o in scene.objects if o.shape == "disk" and o.emitter is not None]
    out = []
    for i, name in enumerate(dof.targets):
        try:
            out.append((f"dof.targets[{i}]", scene.object(name)))
        except KeyError:
            out.append((f"dof.targets[{i}]", name))  # reported by config_problems
    return out


def depth_m(cam: CameraModel, point_w: ArrayLike) -> float:
    """Camera-space z (metres) of a world point."""
    return float(cam.depth(point_w)[0])


def project_px(cam: CameraModel, point_w: ArrayLike) -> np.ndarray:
    """Pixel ``(u, v)`` of a world point through the lens centre."""
    return cam.project(point_w)[0]


def source_diameter_px(cam: CameraModel, target: Target) -> float:
    """Diameter (pixels) of the disk's sharp image, ``2 r fx / z`` (exact for a disk facing the camera)."""
    return 2.0 * target.radius_m * cam.fx / depth_m(cam, target.centre_w)


def _target_problem(cam, obj) -> str | None:
    """Why a scene object cannot serve as a target for this camera (``None`` if it can)."""
    if obj.shape != "disk" or obj.emitter is None:
        what = "not emissive" if obj.shape == "disk" else f"a {obj.shape}"
        return f"{obj.name!r} is {what}: a target is an emissive disk facing the camera, whose sharp image size is known exactly"
    s = obj.scale_vector()
    if not math.isclose(s[0], s[1], rel_tol=1e-9):
        return f"{obj.name!r} is scaled differently in x and y (scale {list(s)}): a target must stay a circle"
    z = depth_m(cam, obj.position)
    if not z > 0:
        return f"{obj.name!r} is behind the camera (depth {z:.4g} m): targets must lie in front of the lens"
    normal = obj.rotation_matrix() @ np.array([0.0, 0.0, 1.0])
    if 1.0 + float(normal @ cam.R[2]) > FACING_TOL:
        return f"{obj.name!r} does not face the camera: its normal (local +z) must point back along the optical axis"
    u, v = project_px(cam, obj.position)
    if not (-0.5 <= u <= cam.width - 0.5 and -0.5 <= v <= cam.height - 0.5):
        return f"{obj.name!r} projects outside the image, at ({u:.1f}, {v:.1f}) px"
    return None


def resolve_targets(loaded: LoadedConfig) -> list[Target]:
    """The validated targets of a loaded config with a ``[dof]`` table."""
    out = []
    for _, obj in _candidates(loaded.dof, loaded.scene):
        r = obj.radius * float(obj.scale_vector()[0])
        out.append(Target(obj.name, np.asarray(obj.position, float), r, tuple(obj.emitter.radiance)))
    return out


def window_half_px(cam: CameraModel, targets: list[Target]) -> list[int]:
    """Half-size (pixels) of each target's square measuring window.

    Half the Chebyshev distance to the nearest other target's image, so that
    windows never overlap; a target alone gets the whole image.
    """
    uv = np.array([project_px(cam, t.centre_w) for t in targets])
    out = []
    for i in range(len(targets)):
        d = np.delete(np.abs(uv - uv[i]).max(axis=1), i)
        nearest = d.min() if d.size else 2.0 * max(cam.width, cam.height)
        out.append(max(1, int(math.ceil(nearest / 2.0)) - 1))
    return out


# ------------------------------------------------------------------ checks
def config_problems(loaded: LoadedConfig, dof: DofCfg) -> list[str]:
    """``key: message`` for every problem of a ``[dof]`` table (empty when fine).

    Parameters
    ----------
    loaded : render.config.LoadedConfig
        The validated frame config (its camera and scene).
    dof : render.dof.config.DofCfg
        The validated ``[dof]`` table.
    """
    camera, scene = loaded.camera, loaded.scene
    if camera.model != "thin_lens":
        return [f"camera.model: the [dof] sweep needs a 'thin_lens' camera (got {camera.model!r})"]
    out = []
    if camera.has_distortion:
        out.append("camera.distortion: the blur measurement needs an undistorted lens (all coefficients 0)")
    if camera.fx != camera.fy or camera.K[0, 1] != 0.0:
        out.append(f"camera.fy: the blur measurement needs square pixels without skew (fx {camera.fx:g}, fy {camera.fy:g}, skew {camera.K[0, 1]:g})")
    if camera.has_motion:
        out.append("camera.motion: the blur measurement needs a still camera (motion blur would add to the defocus)")
    f = camera.focal_length_m
    for i, s in enumerate(dof.focus_distances_m):
        if s <= f:
            out.append(f"dof.focus_distances_m[{i}]: must be beyond the focal length {f * 1e3:g} mm (got {s} m): nothing can be in focus")
    if dof.gif_focus_range_m is not None:
        a, b = dof.gif_focus_range_m
        if not a < b:
            out.append(f"dof.gif_focus_range_m: must be [near, far] with near < far (got {dof.gif_focus_range_m})")
        elif a <= f:
            out.append(f"dof.gif_focus_range_m[0]: must be beyond the focal length {f * 1e3:g} mm (got {a} m)")
    if dof.coc_mm is not None and dof.coc_px is not None:
        out.append("dof.coc_px: give the circle of confusion as coc_mm or coc_px, not both")
    if scene is None:
        return out + ["dof.targets: the depth-of-field targets must come from a scene in our TOML format, not Mitsuba XML"]
    candidates = _candidates(dof, scene)
    if not candidates:
        return out + ["dof.targets: the scene has no emissive disk to measure the blur on"]
    good = []
    for key, obj in candidates:
        if isinstance(obj, str):
            out.append(f"{key}: no object named {obj!r} in the scene")
            continue
        problem = _target_problem(camera, obj)
        if problem:
            out.append(f"{key}: {problem}")
        else:
            good.append(obj)
    for i, a in enumerate(good):
        for b in good[i + 1:]:
            d = float(np.abs(project_px(camera, a.position) - project_px(camera, b.position)).max())
            if d < MIN_SPACING_PX:
                out.append(f"dof.targets: {a.name!r} and {b.name!r} are {d:.1f} px apart in the image, too close to measure apart (>= {MIN_SPACING_PX:g} px)")
    return out


# ------------------------------------------------------------------ sweep
def _setting(loaded, index, f_number, focus_m) -> Setting:
    """The :class:`Setting` for one lens: the config's camera with that f-number and focus."""
    cam = loaded.camera.with_lens(f_number=float(f_number), focus_distance_m=float(focus_m))
    f, s_o = cam.focal_length_m, cam.focus_distance_m
    pitch = thin_lens.image_distance(f, s_o) / cam.fx  # what one pixel of this image spans on the sensor
    dof = loaded.dof
    if dof.coc_mm is not None:
        coc_m = dof.coc_mm * 1e-3
    else:
        coc_m = (dof.coc_px if dof.coc_px is not None else DEFAULT_COC_PX) * pitch
    near, far = thin_lens.dof_limits(f, cam.f_number, s_o, coc_m)
    return Setting(index, cam.f_number, s_o, cam, coc_m, coc_m / pitch,
                   thin_lens.hyperfocal_distance(f, cam.f_number, coc_m), near, far)


def plan_sweep(loaded: LoadedConfig) -> list[Setting]:
    """The panels: focus distances down (outer loop), f-numbers across (inner loop)."""
    dof = loaded.dof
    pairs = [(s, n) for s in dof.focus_distances_m for n in dof.f_numbers]
    return [_setting(loaded, i, n, s) for i, (s, n) in enumerate(pairs)]


def plan_focus_pull(loaded: LoadedConfig, first_index: int) -> list[Setting]:
    """Frames of the focus pull: focus distances evenly spaced in 1/s (even steps of blur).

    Parameters
    ----------
    loaded : render.config.LoadedConfig
    first_index : int
        Seed index of the first frame (after the panels').
    """
    dof = loaded.dof
    if dof.gif_focus_range_m is not None:
        near, far = dof.gif_focus_range_m
    else:
        depths = [depth_m(loaded.camera, t.centre_w) for t in resolve_targets(loaded)]
        # a target nearer than the focal length cannot be focused on; one
        # target alone (or targets close together) still gets a visible pull
        near = max(min(depths), 1.05 * loaded.camera.focal_length_m)
        far = max(max(depths), 2.0 * near)
    n_f = dof.gif_f_number if dof.gif_f_number is not None else min(dof.f_numbers)
    focus = 1.0 / np.linspace(1.0 / near, 1.0 / far, dof.gif_frames)
    return [_setting(loaded, first_index + k, n_f, float(s)) for k, s in enumerate(focus)]
