"""Load a scene once; render beauty passes and exact ground truth for any camera.

The beauty image is Mitsuba's path tracer through our :class:`OpenCVCamera`.
Ground truth is a separate, single wavefront of chief rays through the pixel
centres intersected with ``scene.ray_intersect`` (not the ``aov`` integrator:
in Mitsuba 3.9.1 a nested ``aov`` integrator runs the path tracer twice, and
its ``depth`` is measured from the near-clip plane, DESIGN.md).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator, Sequence

import numpy as np

from ..camera.model import CameraModel
from ..errors import EngineError, SceneError
from . import slices
from .kernel import COLOUR_KEYS, RECOLOURABLE_MATERIALS, SCALAR_MATERIAL_PARAMETERS, KernelSpec
from .setup import start
from .tiles import tile_seed


def _aligned(a: np.ndarray, alignment: int = 64) -> np.ndarray:
    """A copy of ``a`` whose memory starts on an ``alignment``-byte boundary.

    Dr.Jit uses a numpy array's memory in place and compiles the kernel for
    its alignment: an array that happens to sit off a 32-byte boundary gives
    another kernel (unaligned loads), a recompile in the middle of a dataset.
    """
    buf = np.empty(a.nbytes + alignment, np.uint8)
    start = -buf.ctypes.data % alignment
    out = buf[start:start + a.nbytes].view(a.dtype).reshape(a.shape)
    out[...] = a
    return out


def _film(spec: KernelSpec, film_weights) -> dict:
    """An RGB ``hdrfilm``; with ``film_weights`` (spectral variant with a sensor) a
    ``specfilm`` whose three channels are the sensor's weights ``S_c(lambda) lambda / 1 um``
    (:meth:`render.sensor.channels.Sensitivities.film_weights`).
    """
    base = {"width": spec.tiles.width, "height": spec.tiles.height, "rfilter": {"type": "box"}}
    if film_weights is None:
        return {"type": "hdrfilm", "pixel_format": "rgb", **base}
    wavelengths_nm, weights = film_weights
    wl = ", ".join(f"{w:.6f}" for w in wavelengths_nm)
    film = {"type": "specfilm", "component_format": "float32", **base}
    for i, channel in enumerate(weights):  # specfilm orders channels by name: ch0 R, ch1 G, ch2 B
        film[f"ch{i}"] = {"type": "irregular", "wavelengths": wl, "values": ", ".join(f"{v:.9g}" for v in channel)}
    return film


def registry_id(mi, si):
    """The registry id of the top-level shape a ray hit: the instance's for a shape inside a ``shapegroup``."""
    import drjit as dr

    instance = dr.reinterpret_array(mi.UInt32, si.instance)
    return dr.select(instance != 0, instance, dr.reinterpret_array(mi.UInt32, si.shape))


class Engine:
    """A Mitsuba scene with our camera, loaded once; renders radiance and ground truth.

    Parameters
    ----------
    loaded : render.config.LoadedConfig
        The validated config (camera, scene, render settings, shutter).
    spec : KernelSpec, optional
        What the kernel compiles (default ``KernelSpec.of(loaded)``); a
        dataset passes one that covers all its frames, so no frame recompiles.
    film_weights : tuple, optional
        ``(wavelengths_nm (n,), weights (3, n))`` of a spectral film; ``None``
        for RGB. Required when ``spec.spectral_film``.
    own_materials : dict of int -> dict, optional
        Asset objects (instance id) whose materials are set per frame
        (:meth:`set_asset_materials`): field -> load-time value
        (:func:`render.engine.asset_builder.add_asset`). Each gets meshes
        and BSDFs of its own, in world space (not instanced).
    """

    def __init__(self, loaded, spec: KernelSpec | None = None, film_weights=None, own_materials: dict | None = None):
        cfg = loaded.cfg
        self.spec = spec = spec if spec is not None else KernelSpec.of(loaded)
        if spec.spectral_film != (film_weights is not None):
            raise ValueError("film_weights go with a spectral film (spec.spectral_film), and only there")
        self.mi = mi = start(spec.variant, cfg.render.threads)
        cam = loaded.camera
        self.width, self.height = spec.width, spec.height
        self.timed, self.distorted = spec.timed, spec.distorted
        self.time_slices, self.max_time_slices = cfg.render.time_slices, cfg.render.max_time_slices
        sensor = {
            "type": "opencv_camera",
            "model": spec.model,
            "orthographic": spec.model == "orthographic",
            "thin_lens": spec.model == "thin_lens",
            "distorted": self.distorted,
            "timed": self.timed,
            "image_width": spec.width,
            "image_height": spec.height,
            "shutter_open": 0.0,
            "shutter_close": 1.0 if self.timed else 0.0,
            "film": _film(spec, film_weights),
            # every pass sets its own count (pass_counts); 1 loads without the
            # stratified samplers' "rounded up" warning for counts like 37
            "sampler": {"type": spec.sampler, "sample_count": 1},
        }
        if spec.lens:  # a real lens: its surfaces are unrolled into the ray generator
            sensor["lens_structure"] = spec.lens
        integrator = {"type": "path", "max_depth": spec.max_depth}
        self.moving = None  # objects with a velocity (a Mitsuba XML scene has none)
        t0 = time.perf_counter()
        try:
            if loaded.scene is not None:
                from .scene_builder import build_dict

                self._own_bsdfs = {}  # instance id -> its own BSDFs (own_materials), set by set_asset_materials
                # shape id -> (vertices, normals) of a mesh at its load-time pose; an asset's world-space part's in the
                # asset frame: set_objects poses those by the object's own matrix
                self._mesh_at_load = {}
                d = build_dict(loaded.scene, own_materials, self._own_bsdfs, self._mesh_at_load)
                d["sensor"] = sensor
                d["integrator"] = integrator
                self.scene = mi.load_dict(d, optimize=False)
                # an asset's shapegroup (not among scene.shapes(), maybe shared by several instances): its instance
                # alone needs it for the amodal masks
                self._groups = {k: v["shape"] for k, v in d.items() if isinstance(v, dict) and v.get("type") == "instance"}
                self.object_names = [o.name for o in loaded.scene.objects]
                from .motion import MovingObjects

                self.moving = MovingObjects(self.scene, loaded.scene.objects, spec.moving)
            else:
                from .xml_scene import load_xml

                self.scene, self.object_names = load_xml(mi, loaded, sensor, integrator)
                self._groups, self._own_bsdfs, self._mesh_at_load = {}, {}, {}
        except (SceneError, EngineError):
            raise
        except Exception as e:  # Mitsuba's own loader: broken meshes, textures, XML
            raise SceneError(f"{cfg.scene.file}: Mitsuba cannot load the scene: {str(e).splitlines()[0] if str(e) else type(e).__name__}")
        self.load_s = time.perf_counter() - t0
        self.sensor = self.scene.sensors()[0]
        self.set_camera(cam, loaded.exposure_s, loaded.line_time_s)
        self._shape_ids = self._instance_table()  # registry id -> the load-time instance id of its shape
        self._id_table = self._shape_ids  # registry id -> the frame's instance id (set_instances)
        self._shape_of = None  # the frame's instance id -> the load-time one (None: the same)
        self._loaded_scene = loaded.scene  # object poses at load time, for set_objects
        self._object_params = None  # mi.traverse(scene), made by the first set_objects
        self._ghost_pass = None
        self._pixels = {}  # (kind, file, encoding) -> the TensorXf a load makes of an image (set_objects, set_lights)
        self._own_params = {}  # instance id -> per own BSDF, (field -> its key in the scene's mi.traverse, the BSDF's mi.traverse)
        self._param_owners = None  # (id of the object holding a parameter, its name) -> its key in the scene's mi.traverse
        self._own_values = {}  # instance id -> field -> the value set_asset_materials gave it last
        self._world_shapes = None  # instance id -> its asset's world-space parts (mi.Shape), found once (_world_parts)

    # ------------------------------------------------------------ loading
    def _instance_table(self):
        """Lookup from Mitsuba's shape registry id to our instance id (0 = background)."""
        import drjit as dr

        mi = self.mi
        pairs = []
        from .asset_builder import world_part_instance

        for shape in self.scene.shapes():
            sid = shape.id()
            inst = int(sid[3:]) if sid.startswith("obj") and sid[3:].isdigit() else world_part_instance(sid)
            rid = int(dr.reinterpret_array(mi.UInt32, mi.ShapePtr(shape))[0])
            pairs.append((rid, inst))
        table = np.zeros(max([r for r, _ in pairs], default=0) + 1, np.uint32)
        for rid, inst in pairs:
            table[rid] = inst
        return table

    # ------------------------------------------------------------ camera
    @property
    def threads_used(self) -> int:
        """Dr.Jit's worker threads (the thread pool this process renders with)."""
        import drjit as dr

        return int(dr.thread_count())

    def set_camera(self, cam: CameraModel, exposure_s: float = 0.0, line_time_s: float = 0.0) -> None:
        """Change the camera without recompiling (same size and structure)."""
        problem = self.spec.admits(cam, exposure_s, line_time_s)
        if problem:
            raise EngineError(problem)
        self.sensor.configure(cam, exposure_s, line_time_s)
        self.camera = cam
        self.exposure_s, self.line_time_s = exposure_s, line_time_s
        self.slice_plan = self._plan_slices()

    def _plan_slices(self):
        """Time slices for the moving objects (one slice when nothing moves)."""
        H, lt, exp = self.height, self.line_time_s, self.exposure_s
        if not self.moving or not self.timed:
            return slices.plan_slices(H, lt, exp, 1)
        duration = slices.frame_duration_s(H, lt, exp)
        times = slices.speed_times_s(duration, self.moving.max_turn_rad(duration))
        speed = max(slices.track_speed_px_per_s(track, duration, self.camera) for track in self.moving.tracks(times))
        count = self.time_slices
        if count == "auto":
            count = slices.auto_slice_count(speed, duration, self.max_time_slices)
        return slices.plan_slices(H, lt, exp, count, speed)

    def set_object_poses(self, poses: dict | None) -> None:
        """Pose moving objects by functions of time instead of their velocity (a sequence's trajectories).

        Parameters
        ----------
        poses : dict of int -> callable, or None
            Instance id (one of ``spec.moving``) -> ``pose(time_s)``, the
            object's 4x4 local -> world matrix (as ``Object.to_world``) at
            ``time_s`` seconds after the frame's start; used by every time
            slice, the ground truth and the probes from now on. ``None``:
            objects move by their velocity again. The time slices are planned
            anew (their count follows the image speed of the new motion).
        """
        if self.moving is None:
            if poses:
                raise EngineError("a Mitsuba XML scene has no objects that can move")
            return
        self.moving.set_poses(poses)
        self.slice_plan = self._plan_slices()

    def slice_metadata(self) -> dict:
        """What the frame's JSON records of the time slices (empty when nothing moves)."""
        if not self.moving:
            return {}
        plan = self.slice_plan
        return {"time_slices": plan.count, "time_slices_rendered": sum(plan.active(k) for k in range(plan.count)),
                "slice_motion_px": plan.motion_px if np.isfinite(plan.motion_px) else None,
                "slice_bounds_s": plan.bounds_s.tolist()}

    # ------------------------------------------------------------ objects
    def set_objects(self, objects: dict) -> None:
        """Re-pose and recolour objects through ``mi.traverse`` (data only: no recompile).

        Parameters
        ----------
        objects : dict of int -> (Object, Material)
            Instance id -> the object's new description (our scene format)
            and its resolved material. Applied: the transform (``position``,
            ``rotation_deg``, ``scale``), the area emitter's radiance and the
            RGB colour of a diffuse, plastic or principled material. Mesh shapes (boxes,
            .obj, .ply) hold world-space vertices: they are re-posed from
            their load-time pose by ``M_new M_load^-1`` (normals by its
            inverse transpose). The caller has checked that nothing else
            differs (:func:`render.dataset.scene_diff.object_changes`).
        """
        import drjit as dr

        from .scene_builder import bsdf_parameter, colour_parameter, object_to_world, shape_key

        mi = self.mi
        if self._object_params is None:
            self._object_params = mi.traverse(self.scene)
        params = self._object_params
        for iid, (obj, material) in objects.items():
            key = shape_key(iid)
            matrix = object_to_world(obj)
            relative = matrix @ np.linalg.inv(object_to_world(self._loaded_scene.objects[iid - 1]))
            if f"{key}.to_world" in params:
                params[f"{key}.to_world"] = mi.AffineTransform4f(matrix)
            elif obj.shape != "asset":
                self._pose_mesh(params, key, relative)
            for part in self._world_parts(iid):  # an asset's emissive parts, an own-material asset's parts: world-space meshes
                self._pose_mesh(params, part.id(), matrix)  # from the asset frame (build_dict), not a parked speck's float32 vertices
            if obj.shape == "asset":
                continue
            if obj.emitter is not None:
                params[f"{key}.emitter.radiance.value"] = mi.Color3f(*obj.emitter.radiance)
            colour = getattr(material, COLOUR_KEYS.get(material.type, "color"))
            if isinstance(colour, list) and material.type in RECOLOURABLE_MATERIALS:
                params[f"{key}.bsdf.{colour_parameter(material)}"] = mi.Color3f(*colour)
            elif getattr(colour, "type", None) == "image" and material.type in ("diffuse", "plastic"):
                params[f"{key}.bsdf.{colour_parameter(material, 'data')}"] = self._image(colour)
            for field, name in SCALAR_MATERIAL_PARAMETERS.get(material.type, {}).items():
                value = material.ggx_alpha if material.type == "rough_conductor" else getattr(material, field)
                parameter = f"{key}.bsdf.{bsdf_parameter(material, name)}"
                if isinstance(value, float) and parameter in params:  # a Python float would be a literal: a new kernel
                    params[parameter] = dr.opaque(mi.Float, value)
        params.update()

    def set_asset_materials(self, materials: dict) -> None:
        """Set the own materials of asset objects (``own_materials`` at load) through ``mi.traverse``: data only, no recompile.

        Parameters
        ----------
        materials : dict of int -> dict
            Load-time instance id -> field -> value, the fields of
            :data:`~render.engine.asset_builder.OWN_FIELDS` it was loaded
            with: ``base_color`` an RGB triple (linear), ``roughness`` and
            ``metallic`` numbers in [0, 1], ``base_color.file`` an image file
            (read once per file, decoded as a scene's image texture). Every
            material of the object's file takes them; a field already holding
            its value is left alone (a parked slot costs nothing).
        """
        import drjit as dr

        from ..scene.description import ImageTexture
        from .asset_builder import own_parameter

        mi = self.mi
        if self._object_params is None:
            self._object_params = mi.traverse(self.scene)
        params = self._object_params
        images = []
        for iid, values in materials.items():
            if iid not in self._own_params:
                self._own_params[iid] = self._scene_keys(params, self._own_bsdfs[iid])
            held = self._own_values.setdefault(iid, {})
            changed = {f: v for f, v in values.items() if held.get(f) != v}  # a parked slot keeps its values: nothing to do
            held.update(changed)
            for keys, own in self._own_params[iid]:
                for field, value in changed.items():
                    if field == "base_color":
                        params[keys[field]] = mi.Color3f(*value)
                    elif field == "base_color.file":
                        images.append((own, own_parameter(own, field), self._image(ImageTexture(type="image", file=value))))
                    else:  # a Python float would be a literal: a new kernel
                        params[keys[field]] = dr.opaque(mi.Float, value)
        params.update()
        # a bitmap given new pixels derives its state from them lazily: one bitmap at a time, each through its own
        # BSDF's parameters, evaluated now (one update of them all fuses their work into a kernel that differs with
        # the frame's mix of images; left lazy, the next update evaluates it, a kernel of its own)
        for own, key, pixels in images:
            own[key] = pixels
            own.update()
            dr.eval(own[key])

    def _scene_keys(self, params, bsdfs) -> list:
        """Per BSDF of ``bsdfs``: field -> the key of ``params`` (the scene's ``mi.traverse``) that sets it, and the BSDF's own traverse.

        The scene names a shapegroup's BSDFs by traversal order (``shape_3.part0.bsdf...``): a parameter is
        found by the object that holds it (a texture of the BSDF) and its name.
        """
        from .asset_builder import OWN_FIELDS, own_parameter

        if self._param_owners is None:
            self._param_owners = {(id(node), key.rsplit(".", 1)[-1]): key for key, (_, _, node, _) in params.properties.items()}
        out = []
        for own in map(self.mi.traverse, bsdfs):
            names = {field: own_parameter(own, field) for field in OWN_FIELDS}
            out.append(({field: self._param_owners[(id(own.properties[name][2]), name.rsplit(".", 1)[-1])]
                         for field, name in names.items() if name is not None}, own))  # None: not loaded with this field
        return out

    def set_instances(self, shape_of: dict, names: list) -> None:
        """Label a frame's objects with ids of their own: the shapes a loaded scene holds, renumbered (numpy only).

        A dataset with a ``[placement]`` loads a pool of asset instances and
        shows a frame's placed objects on some of them
        (:mod:`render.dataset.placed`): the frame's objects are numbered
        1..N as its scene lists them, and a shape of no frame object (a
        parked instance, a distractor) is background (id 0) in every label.
        The renumbering is a lookup applied to the ray casts' results, so no
        kernel changes.

        Parameters
        ----------
        shape_of : dict of int -> int
            The frame's instance id -> the instance id its shape had when the
            scene was loaded (:meth:`set_objects` keys).
        names : list of str
            The frame's object names, in instance-id order (``len(names)``
            ids; those missing from ``shape_of`` have no shape).
        """
        remap = np.zeros(max([*shape_of.values(), int(self._shape_ids.max(initial=0))]) + 1, np.uint32)
        for iid, load_iid in shape_of.items():
            remap[load_iid] = iid
        self._id_table = remap[self._shape_ids]
        self._shape_of = dict(shape_of)
        self.object_names = list(names)

    def _load_id(self, instance_id: int) -> int:
        """The load-time instance id of the shape showing the frame's object ``instance_id`` (0: none)."""
        return instance_id if self._shape_of is None else self._shape_of.get(instance_id, 0)

    def _image(self, where):
        """The pixels (TensorXf) a scene load makes of an image texture or an envmap light's file, read once per file."""
        from .scene_builder import envmap_dict, texture_dict

        mi = self.mi
        envmap = getattr(where, "type", None) == "envmap"
        key = ("envmap", where.file, None) if envmap else ("texture", where.file, where.encoding)
        if key not in self._pixels:
            import drjit as dr

            made = mi.load_dict(envmap_dict(where) if envmap else texture_dict(where, (1.0, 1.0)))
            data = mi.TensorXf(mi.traverse(made)["data"])
            dr.eval(data)  # evaluated now, like every later frame's: the set-up kernels see one kind of input
            self._pixels[key] = data
        return self._pixels[key]

    def set_lights(self, lights: dict) -> None:
        """Set lights' values through ``mi.traverse`` (data only: no recompile).

        Parameters
        ----------
        lights : dict of int -> render.scene.description.Light
            Index in the scene's lights -> its new description. Applied (per
            type, :data:`~render.engine.kernel.LIGHT_DATA_FIELDS`): a point
            light's position, a spot's frame, a directional light's
            direction, each one's RGB (``temperature_k`` included); an
            envmap's image (read once per file, as a load reads it), scale
            and rotation; a sunsky's sun direction, turbidity and albedo
            (its ``sun_scale`` and ``sky_scale`` are compiled in). The caller has checked that nothing else differs
            (:func:`render.dataset.scene_diff.light_changes`).
        """
        import drjit as dr

        from .scene_builder import directional_to_world, envmap_to_world, spot_to_world, sun_direction

        mi = self.mi
        if self._object_params is None:
            self._object_params = mi.traverse(self.scene)
        params = self._object_params
        for index, light in lights.items():
            key = f"light{index}"
            if light.type == "point":
                params[f"{key}.position"] = mi.Point3f(*light.position)
            elif light.type == "spot":
                params[f"{key}.to_world"] = mi.AffineTransform4f(np.array(spot_to_world(light).matrix))
            elif light.type == "directional":
                params[f"{key}.to_world"] = mi.AffineTransform4f(np.array(directional_to_world(light).matrix))
            elif light.type == "envmap":
                params[f"{key}.data"] = self._image(light)
                params[f"{key}.scale"] = dr.opaque(mi.Float, float(light.scale))  # a Python float would be a literal: a new kernel
                params[f"{key}.to_world"] = mi.AffineTransform4f(np.array(envmap_to_world(light).matrix))
            elif light.type == "sunsky":
                if light.sun_direction is not None:
                    params[f"{key}.sun_direction"] = mi.Vector3f(*sun_direction(light))
                params[f"{key}.turbidity"] = dr.opaque(mi.Float, float(light.turbidity))
                params[f"{key}.albedo.value"] = dr.opaque(mi.Float, float(light.albedo))
            if light.type in ("point", "spot"):
                params[f"{key}.intensity.value"] = mi.Color3f(*light.rgb())
            elif light.type == "directional":
                params[f"{key}.irradiance.value"] = mi.Color3f(*light.rgb())
            elif light.type == "constant":
                params[f"{key}.radiance.value"] = mi.Color3f(*light.rgb())
        params.update()

    def set_emission(self, radiance: dict, intensity: dict) -> None:
        """Set area emitters' radiance and lights' intensity through ``mi.traverse`` (data only: no recompile).

        Parameters
        ----------
        radiance : dict of int -> (3,) RGB
            Instance id of an object with an area emitter -> its radiance (W m^-2 sr^-1).
        intensity : dict of int -> (3,) RGB
            Index of a point or spot light in the scene's lights -> its intensity (W/sr).
        """
        from .scene_builder import shape_key

        mi = self.mi
        if self._object_params is None:
            self._object_params = mi.traverse(self.scene)
        params = self._object_params
        for iid, rgb in radiance.items():
            params[f"{shape_key(iid)}.emitter.radiance.value"] = mi.Color3f(*[float(c) for c in rgb])
        for index, rgb in intensity.items():
            params[f"light{index}.intensity.value"] = mi.Color3f(*[float(c) for c in rgb])
        params.update()

    def _world_parts(self, iid: int) -> list:
        """An asset's world-space parts (``mi.Shape``): emissive, or all of an own-material asset's (:mod:`render.engine.asset_builder`).

        Found in one pass over the scene's shapes, the first time: a loaded
        scene's shapes never change, and every frame's ``set_objects`` asks
        for every object's.
        """
        if self._world_shapes is None:
            from .asset_builder import world_part_instance

            self._world_shapes = {}
            for shape in self.scene.shapes():
                owner = world_part_instance(shape.id())
                if owner:
                    self._world_shapes.setdefault(owner, []).append(shape)
        return self._world_shapes.get(iid, [])

    def _pose_mesh(self, params, key, relative):
        """Set a mesh's vertices (and normals) to ``relative`` (4x4) applied to those ``_mesh_at_load`` holds.

        A mesh's load-time world-space vertices (``relative``: new pose times the load pose's inverse), or an
        asset's world-space part in its asset frame (``relative``: the object's pose).
        """
        import drjit as dr

        mi = self.mi
        if key not in self._mesh_at_load:
            vertices = np.asarray(params[f"{key}.vertex_positions"], np.float64).reshape(-1, 3)
            nkey = f"{key}.vertex_normals"
            normals = np.asarray(params[nkey], np.float64).reshape(-1, 3) if nkey in params and dr.width(params[nkey]) else None
            self._mesh_at_load[key] = (vertices, normals)
        vertices, normals = self._mesh_at_load[key]
        linear, shift = relative[:3, :3], relative[:3, 3]
        params[f"{key}.vertex_positions"] = mi.Float((vertices @ linear.T + shift).ravel().astype(np.float32))
        if normals is not None:
            n = normals @ np.linalg.inv(linear)  # (L^-T n) for row vectors
            n /= np.linalg.norm(n, axis=1, keepdims=True)
            params[f"{key}.vertex_normals"] = mi.Float(n.ravel().astype(np.float32))

    # ------------------------------------------------------------ rendering
    def pass_counts(self, spp: int) -> list[int]:
        """The one pass of ``spp`` samples per pixel, as the sampler will really take it.

        Every pixel gets its whole count in one stratified pass (the image is
        split in tiles, :mod:`render.engine.tiles`, never in samples).
        Stratified samplers round a count up to a grid they can stratify
        (multijitter: ``a * ceil(n / a)`` with ``a = floor(sqrt(n))``), so the
        count may exceed ``spp`` slightly; the frame's JSON records it.
        """
        sampler = self.sensor.sampler()
        level = self.mi.log_level()
        self.mi.set_log_level(self.mi.LogLevel.Error)  # the rounding is reported in the JSON instead
        try:
            def taken(n: int) -> int:
                sampler.set_sample_count(n)
                return int(sampler.sample_count())

            counts = [taken(spp)]
        finally:
            self.mi.set_log_level(level)
        return counts

    def passes(self, counts: Sequence[int], seeds: Sequence[int],
               progress: Callable[[int, int], None] | None = None) -> Iterator[np.ndarray]:
        """Path-traced linear radiance of each pass, float64 arrays (H, W, 3), one at a time.

        A pass renders every tile of the image (:attr:`spec` ``.tiles``) with
        its whole sample count, tile ``t`` of slice ``k`` seeded by
        :func:`~render.engine.tiles.tile_seed` from the pass's seed. With
        moving objects a pass is the sum of its time slices
        (:attr:`slice_plan`): each slice poses the objects and restricts the
        camera's ray times to the slice; slices that no row sees are skipped,
        so every row gets the pass's samples within its exposure.

        Parameters
        ----------
        counts : sequence of int
            Samples per pixel of each pass (from :meth:`pass_counts`).
        seeds : sequence of int
            One Mitsuba sampler seed per pass.
        progress : callable, optional
            Called as ``progress(done, total)`` after each tile (counted over
            passes and slices).
        """
        if len(seeds) < len(counts):
            raise ValueError(f"{len(counts)} passes need as many seeds (got {len(seeds)})")
        plan, tiles = self.slice_plan, self.spec.tiles
        active = [k for k in range(plan.count) if plan.active(k)]
        done, renders = 0, len(active) * len(counts) * tiles.count
        try:
            for n, seed in zip(counts, seeds):
                acc = np.zeros((self.height, self.width, 3), np.float64)
                for k in active:
                    if self.moving:
                        self.moving.set_time(float(plan.pose_times_s[k]))
                    self.sensor.set_slice(*slices.row_overlap(self.height, self.line_time_s, self.exposure_s, *plan.kernel_bounds(k)))
                    for t, (x0, y0) in enumerate(tiles.origins()):
                        self.sensor.set_tile(x0, y0)
                        img = np.asarray(self.mi.render(self.scene, spp=n, seed=tile_seed(seed, k, t)), dtype=np.float64)
                        rows, cols, tile_rows, tile_cols = tiles.crop(x0, y0)
                        acc[rows, cols] += img[tile_rows, tile_cols]
                        done += 1
                        if progress:
                            progress(done, renders)
                yield acc
        finally:  # back to the whole frame
            self.sensor.set_slice(*slices.row_overlap(self.height, self.line_time_s, self.exposure_s, -np.inf, np.inf))
            self.sensor.set_tile(0, 0)

    def radiance(self, counts: Sequence[int], seeds: Sequence[int], progress: Callable[[int, int], None] | None = None) -> np.ndarray:
        """Path-traced linear radiance, float32 (H, W, 3): the passes (:meth:`passes`) weighted by their samples."""
        acc = None
        for n, img in zip(counts, self.passes(counts, seeds, progress)):
            acc = img * n if acc is None else acc + img * n
        return (acc / sum(counts)).astype(np.float32)

    def radiance_and_error(self, n: int, passes: int, seeds: Sequence[int],
                           progress: Callable[[int, int], None] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Radiance of ``passes`` equal passes of ``n`` spp and its Monte Carlo standard error.

        Each pass is stratified on its own (:meth:`passes`), and the passes
        are independent, so the standard error of their mean is
        ``sqrt(s^2 / passes)`` with ``s^2`` the sample variance of the pass
        images at each pixel (unbiased for any sampler within a pass).

        Returns
        -------
        mean, std_error : ndarray (H, W, 3) float32
            Radiance units (W m^-2 sr^-1 per channel band).
        """
        if passes < 2:
            raise ValueError(f"a standard error needs at least 2 passes (got {passes})")
        total = squares = None
        for img in self.passes([n] * passes, seeds, progress):
            total = img.copy() if total is None else total + img
            squares = img * img if squares is None else squares + img * img
        mean = total / passes
        var = np.maximum(squares / passes - mean * mean, 0.0) * passes / (passes - 1)
        return mean.astype(np.float32), np.sqrt(var / passes).astype(np.float32)

    def ghost_lights(self) -> list:
        """The lights the ghost pass traces for the current camera (:func:`render.engine.ghosts.point_lights`)."""
        from ..camera.extrinsics import camera_centre
        from .ghosts import point_lights

        return point_lights(self.scene, camera_centre(self.camera.R, self.camera.t))

    def ghosts(self, rng: np.random.Generator, pairs=None, direct: bool = True, rays: int | None = None) -> np.ndarray:
        """The ghost pass of the current camera (:mod:`render.engine.ghosts`), (H, W, 3) float32, to add to :meth:`radiance`.

        Parameters
        ----------
        rng : numpy.random.Generator
            The rays' jitter (:meth:`render.seeds.FrameSeeds.ghost_rng`).
        pairs : sequence of (int, int), optional
            Ghost surface pairs (default every pair above the cut-off).
        direct : bool
            Also the lights' own image through the lens.
        rays : int, optional
            Per light and path (default the camera's ``ghost_rays``).
        """
        from .ghosts import GhostPass

        if self._ghost_pass is None:
            self._ghost_pass = GhostPass(self.scene)
        cam = self.camera
        return self._ghost_pass.image(cam, self.ghost_lights(), rng, rays or cam.ghost_rays, pairs, direct)

    def ground_truth(self, albedo: bool = False) -> dict:
        """Exact labels at the pixel centres, from the chief rays (lens centre).

        With camera motion or a rolling shutter, each row is labelled at the
        middle of its own exposure. Moving objects are posed once per group of
        rows whose label times fall in the same time slice, at the group's
        mean label time: a label is then off by at most half a slice's motion
        (:attr:`slice_plan`, ``motion_px``).

        Returns
        -------
        dict of ndarray, each (H, W) or (H, W, 3)
            ``Z`` planar camera depth (m, float32, +inf background; the
            equirectangular model has no image plane: there ``Z`` is the
            distance, docs/ground_truth.md; outside a fisheye's image circle
            every label is background),
            ``distance`` ray length (m), ``normal`` world-space geometric
            normal (unit, 0 background), ``id`` instance id (uint32, 0
            background), ``position`` world-space hit point (m); with
            ``albedo``, also ``albedo`` (H, W, 3): the hit surface's diffuse
            reflectance in [0, 1] (textures included), 1 on a surface with no
            diffuse lobe (a metal, a glass: what Open Image Denoise asks of
            its albedo guide for perfect specular surfaces), 0 background.
            RGB variants only: a spectral render's ``albedo`` is None.
        """
        W, H = self.width, self.height
        out = {"Z": np.empty((H, W), np.float32), "distance": np.empty((H, W), np.float32),
               "normal": np.empty((H, W, 3), np.float32), "id": np.empty((H, W), np.uint32),
               "position": np.empty((H, W, 3), np.float32)}
        albedo = albedo and "spectral" not in self.spec.variant  # a spectral reflectance is no RGB guide without the film's weights
        if albedo:
            out["albedo"] = np.empty((H, W, 3), np.float32)
        for chunk in self._row_chunks():
            for key, value in self._labels(chunk, albedo).items():
                out[key][chunk] = value
        return out

    def _row_chunks(self) -> Iterator[np.ndarray]:
        """The image's rows in chunks, each with the moving objects posed at its rows' label time.

        Rows are labelled at the middle of their exposure (see
        :meth:`ground_truth`); a chunk holds as many rows as a tile has
        pixels, so labels stay within the memory budget.
        """
        W, H = self.width, self.height
        rows = np.arange(H)
        if self.moving:
            label_times = rows * self.line_time_s + 0.5 * self.exposure_s if self.timed else np.zeros(H)
            groups = self.slice_plan.label_groups(label_times)
        else:
            groups = [(None, rows)]
        rows_at_once = max(1, self.spec.tiles.width * self.spec.tiles.height // W)
        for pose_time, group in groups:
            if pose_time is not None:
                self.moving.set_time(pose_time)
            for first in range(0, len(group), rows_at_once):
                yield group[first:first + rows_at_once]

    def _chief_rays(self, rows):
        """The chief rays through the pixel centres of ``rows``, row-major.

        Returns
        -------
        origin, direction : mi.Point3f, mi.Vector3f
            World space (an origin shared by all rays may have width 1).
        inside : mi.Bool or True
            Rays the model really has (``False`` outside a fisheye's image circle).
        tau : mi.Float or float
            Each ray's time (seconds since the frame's start).
        """
        mi, sensor = self.mi, self.sensor
        W = self.width
        pix = (np.asarray(rows, np.uint32)[:, None] * W + np.arange(W, dtype=np.uint32)).ravel()
        idx = mi.UInt32(_aligned(pix))  # from numpy, not a literal offset: no recompilation per group
        row = mi.Float(idx // W)
        u, v = mi.Float(idx % W), row
        tau = sensor.row_time(row, 0.5) if self.timed else 0.0
        origin, direction, inside = sensor.masked_rays(u, v, None, tau)
        return origin, direction, inside, tau

    def amodal_masks(self, only=None) -> np.ndarray:
        """Each object alone: the pixels whose chief ray meets it, whatever lies in front of it.

        For every object, a Mitsuba scene holding only its shape (the very
        shape object of this scene, posed as in this frame: nothing is
        copied or read again) is tested against the chief rays of
        :meth:`ground_truth` (pixel centres, each row at its label time,
        ``scene.ray_test``). That is what a ground-truth pass of a scene
        holding only that object gives, surfaces that coincide with another
        object's (a box standing on the floor) included.

        Parameters
        ----------
        only : iterable of int, optional
            Instance ids to test (the others' masks stay empty); default all.

        Returns
        -------
        ndarray (N, H, W) of bool
            ``[i - 1]`` is the mask of instance id ``i`` (N objects).
        """
        import drjit as dr

        mi, W, n = self.mi, self.width, len(self.object_names)
        shapes = {s.id(): s for s in self.scene.shapes()}
        out = np.zeros((n, self.height * W), bool)
        for chunk in self._row_chunks():
            # made after the chunk's objects are posed (a scene builds its acceleration structure when it
            # loads), each shape under its own id: a dict key becomes the shape's id, and ids name its parameters
            alone = [(i, mi.load_dict({"type": "scene", **self._shapes_of(self._load_id(i + 1), shapes)}, optimize=False))
                     for i in range(n) if (only is None or i + 1 in only) and self._shapes_of(self._load_id(i + 1), shapes)]
            origin, direction, inside, _ = self._chief_rays(chunk)
            ray = mi.Ray3f(origin, direction)
            dr.eval(ray)  # once, for every object
            pixels = (np.asarray(chunk)[:, None] * W + np.arange(W)).ravel()
            for i, scene in alone:
                hit = scene.ray_intersect_preliminary(ray).is_valid()
                if inside is not True:
                    hit = hit & inside
                dr.eval(hit)
                out[i, pixels] = np.broadcast_to(np.asarray(hit, bool).reshape(-1), pixels.shape)
        return out.reshape(n, self.height, W)

    def _shapes_of(self, iid: int, shapes: dict) -> dict:
        """The shapes of object ``iid`` by id: its own, an asset's ``shapegroup`` and its world-space parts."""
        from .asset_builder import world_part_instance
        from .scene_builder import shape_key

        key = shape_key(iid)
        out = {f"{key}_group": self._groups[key]} if key in self._groups else {}
        out.update({k: s for k, s in shapes.items() if k == key or world_part_instance(k) == iid})
        return out

    def object_bounds(self, instance_id: int) -> tuple[np.ndarray, np.ndarray]:
        """World-space axis-aligned bounds ``(lo, hi)`` (m, (3,) each) of an object as this frame poses it."""
        from .scene_builder import shape_key

        iid = self._load_id(instance_id)
        key = shape_key(iid)
        shape = next((s for s in self.scene.shapes() if s.id() == key), None)
        # an own-material asset has no shape of that id: its world-space parts' bounds
        boxes = [shape.bbox()] if shape is not None else [s.bbox() for s in self._world_parts(iid)]
        if not boxes:
            raise EngineError(f"no shape for instance id {instance_id}")
        return np.min([np.array(b.min, float) for b in boxes], axis=0), np.max([np.array(b.max, float) for b in boxes], axis=0)

    def visible_pixels(self, instance_ids) -> dict:
        """Per object, its visible and its amodal pixel counts in this frame's image.

        Visible: pixels whose chief ray first meets the object (the ``id``
        of :meth:`ground_truth`); amodal: pixels whose chief ray meets it at
        all (:meth:`amodal_masks`). Both are exact ray casts at the pixel
        centres, no path tracing.

        Returns
        -------
        dict of int -> (int, int)
            Instance id -> ``(visible, amodal)``.
        """
        ids = set(int(i) for i in instance_ids)
        visible = {i: 0 for i in ids}
        for chunk in self._row_chunks():
            labels = self._labels(chunk)["id"]
            for i in ids:
                visible[i] += int(np.count_nonzero(labels == i))
        amodal = self.amodal_masks(only=ids)
        return {i: (visible[i], int(np.count_nonzero(amodal[i - 1]))) for i in ids}

    def _instances(self, registry_ids: np.ndarray) -> np.ndarray:
        """Our instance ids (0: none) of Mitsuba shape registry ids."""
        table = self._id_table
        return np.where(registry_ids < table.size, table[np.minimum(registry_ids, table.size - 1)], 0)

    def _labels(self, rows, albedo: bool = False) -> dict:
        """Ground truth of the given rows (see :meth:`ground_truth`), arrays (len(rows), W[, 3])."""
        import drjit as dr

        mi, sensor = self.mi, self.sensor
        W = self.width
        origin, direction, inside, tau = self._chief_rays(rows)
        si = self.scene.ray_intersect(mi.Ray3f(origin, direction))
        valid = si.is_valid()
        if inside is not True:  # outside a fisheye's image circle: background
            valid = valid & inside
        inf = mi.Float(float("inf"))
        if self.spec.model == "equirectangular":  # no image plane: Z is the distance
            z = dr.select(valid, si.t, inf)
        else:
            z = dr.select(valid, dr.dot(si.p - sensor.centre_at(tau), sensor.forward_axis(tau)), inf)
        dist = dr.select(valid, si.t, inf)
        normal = dr.select(valid, si.n, mi.Vector3f(0.0))
        rid = dr.select(valid, registry_id(mi, si), 0)
        pos = dr.select(valid, mi.Vector3f(si.p), mi.Vector3f(float("nan")))
        dr.eval(z, dist, normal, rid, pos)
        shape = (len(rows), W)

        def vec(x: mi.Vector3f) -> np.ndarray:
            return np.stack([np.asarray(x.x), np.asarray(x.y), np.asarray(x.z)], axis=-1).astype(np.float32).reshape(*shape, 3)

        ids = self._instances(np.asarray(rid, dtype=np.int64))
        out = {
            "Z": np.asarray(z, np.float32).reshape(shape),
            "distance": np.asarray(dist, np.float32).reshape(shape),
            "normal": vec(normal),
            "id": ids.astype(np.uint32).reshape(shape),
            "position": vec(pos),
        }
        if albedo:
            bsdf = si.bsdf()
            diffuse = mi.has_flag(bsdf.flags(), mi.BSDFFlags.Diffuse)
            reflectance = dr.select(diffuse, bsdf.eval_diffuse_reflectance(si, valid), mi.Color3f(1.0))
            reflectance = dr.clip(dr.select(valid, reflectance, mi.Color3f(0.0)), 0.0, 1.0)
            dr.eval(reflectance)
            out["albedo"] = np.stack([np.asarray(reflectance[i]) for i in range(3)], axis=-1).astype(np.float32).reshape(*shape, 3)
        return out
