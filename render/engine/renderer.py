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


class Renderer:
    """A Mitsuba scene with our camera, loaded once.

    Parameters
    ----------
    loaded : render.config.LoadedConfig
        The validated config (camera, scene, render settings).
    exposure_s, line_time_s : float
        Exposure of one row and rolling-shutter line time (seconds): the
        camera spreads ray times over them when it moves or the shutter rolls.
    timed, distorted : bool, optional
        Force the structural switches of the camera kernel on (a dataset whose
        frames vary motion or distortion keeps one kernel for all frames).
    """

    def __init__(self, loaded, exposure_s: float = 0.0, line_time_s: float = 0.0, timed=None, distorted=None):
        cfg = loaded.cfg
        self.mi = mi = start(cfg.render.variant, cfg.render.threads)
        cam = loaded.camera
        self.width, self.height = cam.width, cam.height
        self.timed = bool(timed) or cam.has_motion or line_time_s > 0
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
            "film": {"type": "hdrfilm", "width": cam.width, "height": cam.height,
                     "rfilter": {"type": "box"}, "pixel_format": "rgb"},
            "sampler": {"type": cfg.render.sampler, "sample_count": cfg.render.spp},
        }
        integrator = {"type": "path", "max_depth": cfg.render.max_depth}
        t0 = time.perf_counter()
        try:
            if loaded.scene is not None:
                from .scene_builder import build_dict

                d = build_dict(loaded.scene)
                d["sensor"] = sensor
                d["integrator"] = integrator
                self.scene = mi.load_dict(d, optimize=False)
                self.object_names = [o.name for o in loaded.scene.objects]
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

    # ------------------------------------------------------------ loading
    def _load_xml(self, path, sensor, integrator):
        from .scene_builder import xml_without_sensor

        mi = self.mi
        text, names = xml_without_sensor(path)
        resolver = mi.Thread.thread().file_resolver()
        resolver.prepend(str(path.parent))
        base = mi.load_string(text, optimize=False)
        # a loaded scene cannot take a new sensor: rebuild it from its objects plus ours
        d = {"type": "scene"}
        for shape in base.shapes():
            d[shape.id()] = shape
        for i, emitter in enumerate(base.emitters()):
            if not emitter.shape():  # area emitters travel with their shape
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
        if cam.has_distortion and not self.distorted or (cam.has_motion or line_time_s > 0) and not self.timed:
            raise EngineError("distortion or motion was off when the scene was loaded: load a new Renderer")
        self.sensor.configure(cam, exposure_s, line_time_s)
        self.camera = cam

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
        acc = None
        done = 0
        for n, seed in zip(counts, seeds):
            img = np.asarray(self.mi.render(self.scene, spp=n, seed=int(seed)), dtype=np.float64)
            acc = img * n if acc is None else acc + img * n
            done += n
            if progress:
                progress(done, total)
        return (acc / total).astype(np.float32)

    def ground_truth(self) -> dict:
        """Exact labels at the pixel centres, from the chief rays (lens centre).

        With camera motion or a rolling shutter, each row is labelled at the
        middle of its own exposure.

        Returns
        -------
        dict of ndarray, each (H, W) or (H, W, 3)
            ``Z`` planar camera depth (m, float32, +inf background),
            ``distance`` ray length (m), ``normal`` world-space geometric
            normal (unit, 0 background), ``id`` instance id (uint32, 0
            background), ``position`` world-space hit point (m).
        """
        import drjit as dr

        mi, sensor = self.mi, self.sensor
        W, H = self.width, self.height
        idx = dr.arange(mi.UInt32, W * H)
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

        def img(x, c=None):
            a = np.asarray(x, dtype=np.float32)
            return a.reshape(H, W) if c is None else a.T.reshape(H, W, c) if a.shape[0] == c else a.reshape(H, W, c)

        rid_np = np.asarray(rid, dtype=np.int64)
        ids = np.where(rid_np < self._id_table.size, self._id_table[np.minimum(rid_np, self._id_table.size - 1)], 0)
        return {
            "Z": img(z),
            "distance": img(dist),
            "normal": img(normal, 3),
            "id": ids.astype(np.uint32).reshape(H, W),
            "position": img(pos, 3),
        }
