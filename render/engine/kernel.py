"""What a frame compiles into its render kernel, and what it only sets as data.

Mitsuba and Dr.Jit compile one megakernel per scene structure. Everything in
a :class:`KernelSpec` is baked into it: changing any of it needs a new
:class:`~render.engine.core.Engine` (a new scene load and a compile).
Everything else (the camera's pose, intrinsics, distortion coefficients, lens,
exposure, line time, object poses, emitter radiance, RGB colours) is
``dr.opaque`` or ``mi.traverse`` data and changes between frames for free
(DESIGN.md, "Facts about the engine").

This is the one place that rule is written: frames, datasets (which keys may
vary, which switches a dataset's kernel needs) and the depth-of-field sweep
ask it. Plain Python: importing this module does not start Mitsuba.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

from .tiles import TilePlan, plan_tiles

if TYPE_CHECKING:
    from ..camera.model import CameraModel
    from ..scene.description import Scene

#: dotted config keys whose value is compiled into the kernel, and why
COMPILED_KEYS = {
    "camera.width": "the image size is compiled into the render kernels: make one dataset per size",
    "camera.height": "the image size is compiled into the render kernels: make one dataset per size",
    "camera.model": "the camera model is compiled into the render kernels: make one dataset per model",
    "render": "render settings (spp, sampler, integrator, variant, threads, time slices) are fixed for a dataset",
    "sensor.sensitivities": "the spectral sensitivities are compiled into the film",
    "camera.lens.prescription": "a real lens's surfaces are unrolled into the render kernels: make one dataset per prescription",
}


#: object fields a loaded scene re-poses through ``mi.traverse`` (the shape's
#: ``to_world`` or a mesh's vertices): data, never a recompile
POSE_FIELDS = frozenset({"position", "rotation_deg", "scale"})
#: material types whose RGB colour is a traversable parameter (with the area
#: emitter's radiance, the only other per-object data)
RECOLOURABLE_MATERIALS = frozenset({"diffuse", "plastic", "principled"})
#: the scene-format key of each recolourable material's RGB colour
COLOUR_KEYS = {"diffuse": "color", "plastic": "color", "principled": "base_color"}
#: per material type, its scalar fields that are traversable parameters (scene-format field -> Mitsuba's name):
#: a rough conductor's GGX alpha, a principled material's roughness and metallic (when constants, not images)
SCALAR_MATERIAL_PARAMETERS = {"rough_conductor": {"roughness": "alpha"}, "principled": {"roughness": "roughness", "metallic": "metallic"}}
#: per light type, the fields a loaded scene sets through ``mi.traverse`` (emitter values, an
#: environment map's pixels and transform, the sun's direction): data, never a recompile. Not a
#: sunsky's sun_scale and sky_scale: Mitsuba 3.9.1 holds them as scalars, literals in the kernel
LIGHT_DATA_FIELDS = {
    "point": frozenset({"position", "intensity", "temperature_k", "on"}),
    "spot": frozenset({"position", "look_at", "intensity", "temperature_k", "on"}),
    "directional": frozenset({"direction", "irradiance", "temperature_k", "on"}),
    "constant": frozenset({"radiance", "temperature_k", "on"}),
    "envmap": frozenset({"file", "rotation_deg", "scale"}),
    "sunsky": frozenset({"sun_direction", "turbidity", "albedo"}),
}


def needs_time(camera: CameraModel, exposure_s: float, line_time_s: float, moving: bool) -> bool:
    """Whether the camera kernel must give each ray a time within the frame.

    Camera motion and a rolling shutter always do; moving objects only when
    the exposure has a length (motion blur), else they are posed once.

    Parameters
    ----------
    camera : render.camera.model.CameraModel
    exposure_s, line_time_s : float
        Row exposure and rolling-shutter line time (seconds).
    moving : bool
        Whether any scene object moves (a velocity or an angular velocity).
    """
    return bool(camera.has_motion or line_time_s > 0 or (moving and exposure_s > 0))


def moving_objects(scene: Scene | None) -> tuple[int, ...]:
    """Instance ids (1-based) of the objects of a scene description that move (a velocity or an angular velocity)."""
    if scene is None:  # a Mitsuba XML scene: nothing moves
        return ()
    return tuple(i for i, o in enumerate(scene.objects, start=1) if o.moves)


def lens_structure(camera: CameraModel) -> str:
    """What a real lens compiles ("" without one).

    Per surface: its number of aspheric terms, whether it refracts, and its
    number of thin films (-1: the surface does not reflect; render.camera.lens.coatings).
    """
    system = camera.lens_system
    if system is None:
        return ""
    films = camera.lens_films if camera.lens_films is not None else (None,) * len(system.surfaces)
    return ",".join(f"{len(s.aspheric)}:{int(r)}:{-1 if f is None else len(f)}" for s, r, f in zip(system.surfaces, system.refracting, films))


@dataclass(frozen=True)
class KernelSpec:
    """The parts of a frame that are compiled into its kernel.

    Attributes
    ----------
    width, height : int
        Film size (pixels).
    model : str
        Camera model: the ray generator's branch.
    variant : str
        Mitsuba variant.
    sampler : str
        Sampler plugin.
    max_depth : int
        Path length of the integrator.
    spectral_film : bool
        The film integrates the sensor's spectral sensitivities (spectral
        variant with a sensor); else an RGB film.
    sensitivities : str or None
        ``[sensor] sensitivities`` of a spectral film (``None``: the box bands).
    distorted : bool
        The ray generator inverts a lens distortion.
    timed : bool
        Rays carry a time within the frame (:func:`needs_time`).
    moving : tuple of int
        Instance ids of the objects that move (rendered in time slices).
    tiles : render.engine.tiles.TilePlan
        The film is one tile of this size (from the image size, the largest pass's spp
        and ``render.memory_gb`` only).
    lens : str
        A real lens's structure, unrolled into the ray generator: per
        surface ``"<aspheric terms>:<refracts>"``, comma separated (""
        for the other models; :func:`lens_structure`).
    """

    width: int
    height: int
    model: str
    variant: str
    sampler: str
    max_depth: int
    spectral_film: bool
    sensitivities: str | None
    distorted: bool
    timed: bool
    moving: tuple
    tiles: TilePlan
    lens: str = ""

    @classmethod
    def of(cls, loaded: Any) -> "KernelSpec":
        """The spec of one frame (a :class:`render.config.LoadedConfig`)."""
        cfg, cam = loaded.cfg, loaded.camera
        moving = moving_objects(loaded.scene)
        spectral_film = cfg.render.variant == "llvm_ad_spectral" and cfg.sensor is not None
        return cls(
            width=cam.width, height=cam.height, model=cam.model, variant=cfg.render.variant,
            sampler=cfg.render.sampler, max_depth=cfg.render.max_depth, spectral_film=spectral_film,
            sensitivities=cfg.sensor.sensitivities if spectral_film else None,
            distorted=cam.has_distortion,
            timed=needs_time(cam, loaded.exposure_s, loaded.line_time_s, bool(moving)),
            moving=moving,
            tiles=plan_tiles(cam.width, cam.height, cfg.render.largest_pass_spp, cfg.render.memory_gb),
            lens=lens_structure(cam),
        )

    def covering(self, other: "KernelSpec") -> "KernelSpec":
        """One spec that renders frames of both: the switches of either turned on.

        Raises
        ------
        ValueError
            When a compiled value (size, model, variant, ...) differs.
        """
        fixed = [f for f in ("width", "height", "model", "variant", "sampler", "max_depth", "spectral_film", "sensitivities", "moving", "tiles", "lens")
                 if getattr(self, f) != getattr(other, f)]
        if fixed:
            raise ValueError(f"{fixed[0]} differs ({getattr(self, fixed[0])!r} vs {getattr(other, fixed[0])!r}): it is compiled into the kernel")
        return replace(self, distorted=self.distorted or other.distorted, timed=self.timed or other.timed)

    def admits(self, camera: CameraModel, exposure_s: float, line_time_s: float) -> str | None:
        """Why this kernel cannot render ``camera`` with that shutter (``None`` if it can)."""
        if (camera.width, camera.height) != (self.width, self.height):
            return "the image size is part of the compiled kernel: load a new Engine to change it"
        if camera.model != self.model:
            return "the camera model is part of the compiled kernel: load a new Engine to change it"
        if lens_structure(camera) != self.lens:
            return "a real lens's surfaces are part of the compiled kernel: load a new Engine to change the prescription"
        if camera.has_distortion and not self.distorted or needs_time(camera, exposure_s, line_time_s, bool(self.moving)) and not self.timed:
            return "distortion or motion was off when the scene was loaded: load a new Engine"
        return None
