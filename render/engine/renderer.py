"""Load a scene once; render beauty passes and exact ground truth for any camera.

The beauty image is Mitsuba's path tracer through our :class:`OpenCVCamera`.
Ground truth is a separate, single wavefront of chief rays through the pixel
centres intersected with ``scene.ray_intersect`` (not the ``aov`` integrator:
in Mitsuba 3.9.1 a nested ``aov`` integrator runs the path tracer twice, and
its ``depth`` is measured from the near-clip plane, DESIGN.md).
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from ..errors import EngineError, SceneError
from ..sensor import rolling_shutter
from .setup import start

#: samples per pass: passes are few and large, since each pass starts the
#: sampler's stratification anew (DESIGN.md); ~2-3 s each on two cores
SAMPLES_PER_PASS = 12_000_000


def plan_passes(pixels: int, spp: int, exact=lambda n: True) -> list[int]:
    """Split ``spp`` into passes of about :data:`SAMPLES_PER_PASS` samples.

    One pass when it is small enough (the sampler may round its count up, as
    it would for a plain Mitsuba render). Otherwise prefers equal passes whose
    size the sampler takes exactly (``exact(n)``: stratified samplers round
    some counts up), trying up to four times the minimum number of passes,
    and else splits as evenly as possible.
    """
    n_min = max(1, min(spp, math.ceil(pixels * spp / SAMPLES_PER_PASS)))
    if n_min == 1:
        return [spp]
    for n in range(n_min, min(spp, 4 * n_min) + 1):
        if spp % n == 0 and exact(spp // n):
            return [spp // n] * n
    base, extra = divmod(spp, n_min)
    return [base + (1 if i < extra else 0) for i in range(n_min)]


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


def _film(cfg, cam) -> dict:
    """An RGB ``hdrfilm``; in the spectral variant with a sensor, a ``specfilm``
    whose three channels are the sensor's weights ``S_c(lambda) lambda / 1 um``
    (:mod:`render.sensor.channels`)."""
    base = {"width": cam.width, "height": cam.height, "rfilter": {"type": "box"}}
    if cfg.render.variant != "llvm_ad_spectral" or cfg.sensor is None:
        return {"type": "hdrfilm", "pixel_format": "rgb", **base}
    from ..sensor.channels import load_sensitivities

    sens = load_sensitivities(cfg.sensor.sensitivities)
    wl = ", ".join(f"{w:.6f}" for w in sens.wavelengths_nm)
    film = {"type": "specfilm", "component_format": "float32", **base}
    for i, weights in enumerate(sens.film_weights()):  # specfilm orders channels by name: ch0 R, ch1 G, ch2 B
        film[f"ch{i}"] = {"type": "irregular", "wavelengths": wl, "values": ", ".join(f"{v:.9g}" for v in weights)}
    return film


class Renderer:
    """A Mitsuba scene with our camera, loaded once.

    Parameters
    ----------
    loaded : render.config.LoadedConfig
        The validated config (camera, scene, render settings).
    exposure_s, line_time_s : float
        Exposure of one row and rolling-shutter line time (seconds): the
        camera spreads ray times over them when it moves, the shutter rolls
        or objects move.
    timed, distorted : bool, optional
        Force the structural switches of the camera kernel on (a dataset whose
        frames vary motion or distortion keeps one kernel for all frames).
    """

    def __init__(self, loaded, exposure_s: float = 0.0, line_time_s: float = 0.0, timed=None, distorted=None):
        cfg = loaded.cfg
        self.mi = mi = start(cfg.render.variant, cfg.render.threads)
        cam = loaded.camera
        self.width, self.height = cam.width, cam.height
        moving = loaded.scene is not None and any(np.any(o.velocity_mps) for o in loaded.scene.objects)
        self.timed = bool(timed) or cam.has_motion or line_time_s > 0 or moving and exposure_s > 0
        self.time_slices, self.max_time_slices = cfg.render.time_slices, cfg.render.max_time_slices
        self.distorted = bool(distorted) or cam.has_distortion
        self.spp = cfg.render.spp
        sensor = {
            "type": "opencv_camera",
            "orthographic": cam.model == "orthographic",
            "thin_lens": cam.model == "thin_lens",
            "distorted": self.distorted,
            "timed": self.timed,
            "shutter_open": 0.0,
            "shutter_close": 1.0 if self.timed else 0.0,
            "film": _film(cfg, cam),
            # every pass sets its own count (pass_counts); 1 loads without the
            # stratified samplers' "rounded up" warning for counts like 37
            "sampler": {"type": cfg.render.sampler, "sample_count": 1},
        }
        integrator = {"type": "path", "max_depth": cfg.render.max_depth}
        self.moving = None  # objects with a velocity (a Mitsuba XML scene has none)
        t0 = time.perf_counter()
        try:
            if loaded.scene is not None:
                from .scene_builder import build_dict

                d = build_dict(loaded.scene)
                d["sensor"] = sensor
                d["integrator"] = integrator
                self.scene = mi.load_dict(d, optimize=False)
                self.object_names = [o.name for o in loaded.scene.objects]
                from .motion import MovingObjects

                self.moving = MovingObjects(self.scene, loaded.scene.objects)
            else:
                self.scene, self.object_names = self._load_xml(Path(cfg.scene.file), sensor, integrator)
        except (SceneError, EngineError):
            raise
        except Exception as e:  # Mitsuba's own loader: broken meshes, textures, XML
            raise SceneError(f"{cfg.scene.file}: Mitsuba cannot load the scene: {str(e).splitlines()[0] if str(e) else type(e).__name__}")
        self.load_s = time.perf_counter() - t0
        self.sensor = self.scene.sensors()[0]
        self.set_camera(cam, exposure_s, line_time_s)
        self._id_table = self._instance_table()
        self._loaded_scene = loaded.scene  # object poses at load time, for set_objects
        self._object_params = None  # mi.traverse(scene), made by the first set_objects
        self._mesh_at_load = {}  # instance id -> (vertices, normals) of a mesh at its load-time pose

    # ------------------------------------------------------------ loading
    def _load_xml(self, path, sensor, integrator):
        from .scene_builder import xml_without_sensor

        mi = self.mi
        text, names = xml_without_sensor(path)
        # the file's relative paths (meshes, textures) resolve against its folder,
        # for this load only: the resolver is process-wide
        saved = mi.FileResolver(mi.file_resolver())
        mi.file_resolver().prepend(str(path.parent))
        try:
            base = mi.load_string(text, optimize=False)
        finally:
            mi.set_file_resolver(saved)
        # a loaded scene cannot take a new sensor: rebuild it from its objects plus ours
        d = {"type": "scene"}
        for shape in base.shapes():
            d[shape.id()] = shape
        for i, emitter in enumerate(base.emitters()):
            if not emitter.get_shape():  # area emitters travel with their shape
                d[f"emitter{i}"] = emitter
        d.update({"sensor": sensor, "integrator": integrator})
        return mi.load_dict(d, optimize=False), names

    def _instance_table(self):
        """Lookup from Mitsuba's shape registry id to our instance id (0 = background)."""
        import drjit as dr

        mi = self.mi
        pairs = []
        for shape in self.scene.shapes():
            sid = shape.id()
            inst = int(sid[3:]) if sid.startswith("obj") and sid[3:].isdigit() else 0
            rid = int(dr.reinterpret_array(mi.UInt32, mi.ShapePtr(shape))[0])
            pairs.append((rid, inst))
        table = np.zeros(max([r for r, _ in pairs], default=0) + 1, np.uint32)
        for rid, inst in pairs:
            table[rid] = inst
        return table

    # ------------------------------------------------------------ camera
    def set_camera(self, cam, exposure_s: float = 0.0, line_time_s: float = 0.0):
        """Change the camera without recompiling (same size and structure)."""
        if (cam.width, cam.height) != (self.width, self.height):
            raise EngineError("the image size is part of the compiled kernel: load a new Renderer to change it")
        needs_time = cam.has_motion or line_time_s > 0 or bool(self.moving) and exposure_s > 0
        if cam.has_distortion and not self.distorted or needs_time and not self.timed:
            raise EngineError("distortion or motion was off when the scene was loaded: load a new Renderer")
        self.sensor.configure(cam, exposure_s, line_time_s)
        self.camera = cam
        self.exposure_s, self.line_time_s = exposure_s, line_time_s
        self.slices = self._plan_slices()

    def _plan_slices(self):
        """Time slices for the moving objects (one slice when nothing moves)."""
        H, lt, exp = self.height, self.line_time_s, self.exposure_s
        if not self.moving or not self.timed:
            return rolling_shutter.plan_slices(H, lt, exp, 1)
        duration = rolling_shutter.frame_duration_s(H, lt, exp)
        speed = max(rolling_shutter.image_speed_px_per_s(c, v, duration, self.camera) for c, v in self.moving.bbox_corners)
        count = self.time_slices
        if count == "auto":
            count = rolling_shutter.auto_slice_count(speed, duration, self.max_time_slices)
        return rolling_shutter.plan_slices(H, lt, exp, count, speed)

    def slice_metadata(self) -> dict:
        """What the frame's JSON records of the time slices (empty when nothing moves)."""
        if not self.moving:
            return {}
        plan = self.slices
        return {"time_slices": plan.count, "time_slices_rendered": sum(plan.active(k) for k in range(plan.count)),
                "slice_motion_px": plan.motion_px if np.isfinite(plan.motion_px) else None,
                "slice_bounds_s": plan.bounds_s.tolist()}

    # ------------------------------------------------------------ objects
    def set_objects(self, objects) -> None:
        """Re-pose and recolour objects through ``mi.traverse`` (data only: no recompile).

        Parameters
        ----------
        objects : dict of int -> (Object, Material)
            Instance id -> the object's new description (our scene format)
            and its resolved material. Applied: the transform (``position``,
            ``rotation_deg``, ``scale``), the area emitter's radiance and the
            RGB colour of a diffuse or plastic material. Mesh shapes (boxes,
            .obj, .ply) hold world-space vertices: they are re-posed from
            their load-time pose by ``M_new M_load^-1`` (normals by its
            inverse transpose). The caller has checked that nothing else
            differs (:func:`render.dataset.scene_diff.object_changes`).
        """
        from .scene_builder import object_to_world, shape_key

        mi = self.mi
        if self._object_params is None:
            self._object_params = mi.traverse(self.scene)
        params = self._object_params
        for iid, (obj, material) in objects.items():
            key = shape_key(iid)
            matrix = object_to_world(obj)
            if f"{key}.to_world" in params:
                params[f"{key}.to_world"] = mi.AffineTransform4f(matrix)
            else:
                self._pose_mesh(params, key, iid, matrix @ np.linalg.inv(object_to_world(self._loaded_scene.objects[iid - 1])))
            if obj.emitter is not None:
                params[f"{key}.emitter.radiance.value"] = mi.Color3f(*obj.emitter.radiance)
            if isinstance(material.color, list) and material.type in ("diffuse", "plastic"):
                inner = "brdf_0." if material.two_sided else ""
                name = "reflectance" if material.type == "diffuse" else "diffuse_reflectance"
                params[f"{key}.bsdf.{inner}{name}.value"] = mi.Color3f(*material.color)
        params.update()

    def _pose_mesh(self, params, key, iid, relative):
        """Set a mesh's vertices (and normals) to ``relative`` (4x4) applied to its load-time pose."""
        import drjit as dr

        mi = self.mi
        if iid not in self._mesh_at_load:
            vertices = np.asarray(params[f"{key}.vertex_positions"], np.float64).reshape(-1, 3)
            nkey = f"{key}.vertex_normals"
            normals = np.asarray(params[nkey], np.float64).reshape(-1, 3) if nkey in params and dr.width(params[nkey]) else None
            self._mesh_at_load[iid] = (vertices, normals)
        vertices, normals = self._mesh_at_load[iid]
        linear, shift = relative[:3, :3], relative[:3, 3]
        params[f"{key}.vertex_positions"] = mi.Float((vertices @ linear.T + shift).ravel().astype(np.float32))
        if normals is not None:
            n = normals @ np.linalg.inv(linear)  # (L^-T n) for row vectors
            n /= np.linalg.norm(n, axis=1, keepdims=True)
            params[f"{key}.vertex_normals"] = mi.Float(n.ravel().astype(np.float32))

    # ------------------------------------------------------------ rendering
    def pass_counts(self, spp: int) -> list[int]:
        """Samples per pixel of each pass, as the sampler will really take them.

        Stratified samplers round a count up to a grid they can stratify
        (multijitter: ``a * ceil(n / a)`` with ``a = floor(sqrt(n))``), so the
        total may exceed ``spp`` slightly; the frame's JSON records it.
        """
        sampler = self.sensor.sampler()
        level = self.mi.log_level()
        self.mi.set_log_level(self.mi.LogLevel.Error)  # the rounding is reported in the JSON instead
        try:
            def taken(n):
                sampler.set_sample_count(n)
                return int(sampler.sample_count())

            counts = [taken(n) for n in plan_passes(self.width * self.height, spp, lambda n: taken(n) == n)]
        finally:
            self.mi.set_log_level(level)
        return counts

    def render_beauty(self, counts, seeds, progress=None) -> np.ndarray:
        """Path-traced linear radiance, float32 array (H, W, 3).

        With moving objects the frame is the sum of its time slices
        (:attr:`slices`): each slice renders every pass with the objects at
        the slice's pose and the camera's ray times restricted to the slice
        (slice ``k`` of a pass uses :func:`rolling_shutter.slice_seed`); slices
        that no row sees are skipped. Every row thus gets at least ``spp``
        samples within its exposure.

        Parameters
        ----------
        counts : sequence of int
            Samples per pixel of each pass (from :meth:`pass_counts`).
        seeds : sequence of int
            One Mitsuba sampler seed per pass.
        progress : callable, optional
            Called as ``progress(done_spp, total_spp)`` after each pass.
        """
        if len(seeds) < len(counts):
            raise ValueError(f"{len(counts)} passes need as many seeds (got {len(seeds)})")
        total = sum(counts)
        plan = self.slices
        active = [k for k in range(plan.count) if plan.active(k)]
        acc = None
        done = 0
        try:
            for k in active:
                if self.moving:
                    self.moving.set_time(float(plan.pose_times_s[k]))
                self.sensor.set_slice(*rolling_shutter.row_overlap(self.height, self.line_time_s, self.exposure_s, *plan.kernel_bounds(k)))
                for n, seed in zip(counts, seeds):
                    img = np.asarray(self.mi.render(self.scene, spp=n, seed=rolling_shutter.slice_seed(seed, k)), dtype=np.float64)
                    acc = img * n if acc is None else acc + img * n
                    done += n
                    if progress:
                        progress(done // len(active), total)
        finally:  # back to the whole frame
            self.sensor.set_slice(*rolling_shutter.row_overlap(self.height, self.line_time_s, self.exposure_s, -np.inf, np.inf))
        return (acc / total).astype(np.float32)

    def ground_truth(self) -> dict:
        """Exact labels at the pixel centres, from the chief rays (lens centre).

        With camera motion or a rolling shutter, each row is labelled at the
        middle of its own exposure. Moving objects are posed once per group of
        rows whose label times fall in the same time slice, at the group's
        mean label time: a label is then off by at most half a slice's motion
        (:attr:`slices`, ``motion_px``).

        Returns
        -------
        dict of ndarray, each (H, W) or (H, W, 3)
            ``Z`` planar camera depth (m, float32, +inf background),
            ``distance`` ray length (m), ``normal`` world-space geometric
            normal (unit, 0 background), ``id`` instance id (uint32, 0
            background), ``position`` world-space hit point (m).
        """
        W, H = self.width, self.height
        rows = np.arange(H)
        if self.moving:
            label_times = rows * self.line_time_s + 0.5 * self.exposure_s if self.timed else np.zeros(H)
            groups = self.slices.label_groups(label_times)
        else:
            groups = [(None, rows)]
        out = {"Z": np.empty((H, W), np.float32), "distance": np.empty((H, W), np.float32),
               "normal": np.empty((H, W, 3), np.float32), "id": np.empty((H, W), np.uint32),
               "position": np.empty((H, W, 3), np.float32)}
        for pose_time, group in groups:
            if pose_time is not None:
                self.moving.set_time(pose_time)
            for key, value in self._labels(group).items():
                out[key][group] = value
        return out

    def _labels(self, rows) -> dict:
        """Ground truth of the given rows (see :meth:`ground_truth`), arrays (len(rows), W[, 3])."""
        import drjit as dr

        mi, sensor = self.mi, self.sensor
        W = self.width
        pix = (np.asarray(rows, np.uint32)[:, None] * W + np.arange(W, dtype=np.uint32)).ravel()
        idx = mi.UInt32(_aligned(pix))  # from numpy, not a literal offset: no recompilation per group
        row = mi.Float(idx // W)
        u, v = mi.Float(idx % W), row
        tau = sensor.row_time(row, 0.5) if self.timed else 0.0
        origin, direction = sensor.rays(u, v, None, tau)
        si = self.scene.ray_intersect(mi.Ray3f(origin, direction))
        valid = si.is_valid()
        inf = mi.Float(float("inf"))
        z = dr.select(valid, dr.dot(si.p - sensor._centre_at(tau), sensor.forward_axis(tau)), inf)
        dist = dr.select(valid, si.t, inf)
        normal = dr.select(valid, si.n, mi.Vector3f(0.0))
        rid = dr.select(valid, dr.reinterpret_array(mi.UInt32, si.shape), 0)
        pos = dr.select(valid, mi.Vector3f(si.p), mi.Vector3f(float("nan")))
        dr.eval(z, dist, normal, rid, pos)
        shape = (len(rows), W)

        def vec(x):
            return np.stack([np.asarray(x.x), np.asarray(x.y), np.asarray(x.z)], axis=-1).astype(np.float32).reshape(*shape, 3)

        rid_np = np.asarray(rid, dtype=np.int64)
        ids = np.where(rid_np < self._id_table.size, self._id_table[np.minimum(rid_np, self._id_table.size - 1)], 0)
        return {
            "Z": np.asarray(z, np.float32).reshape(shape),
            "distance": np.asarray(dist, np.float32).reshape(shape),
            "normal": vec(normal),
            "id": ids.astype(np.uint32).reshape(shape),
            "position": vec(pos),
        }
