"""One frame from config to files: render, ground truth, sensor, ISP, outputs.

:func:`render_frame` is what ``render image`` runs; datasets call
:meth:`FrameRenderer.render` repeatedly on one loaded scene.
"""

from __future__ import annotations

import time
from pathlib import Path

from .engine.renderer import Renderer
from .seeds import FrameSeeds


class FrameRenderer:
    """A loaded scene plus everything needed to turn renders into files.

    Parameters
    ----------
    loaded : render.config.LoadedConfig
        The frame config (the scene is loaded from it once).
    timed, distorted : bool, optional
        Keep the camera kernel's motion / distortion switches on for frames
        that need them later (datasets).
    """

    def __init__(self, loaded, timed=None, distorted=None):
        self.loaded = loaded
        t0 = time.perf_counter()
        exposure, line_time = self.shutter(loaded)
        self.renderer = Renderer(loaded, exposure, line_time, timed=timed, distorted=distorted)
        self.load_s = time.perf_counter() - t0

    @staticmethod
    def shutter(loaded):
        """Exposure and line time (s) that the camera's ray times span."""
        s = loaded.cfg.sensor
        if s is None:
            return 0.0, 0.0
        exposure = s.exposure_s if isinstance(s.exposure_s, float) else 0.0
        return exposure, s.rolling_shutter.line_time_us * 1e-6

    def render(self, loaded, out_dir, stem, frame_index=0, progress=None, extra_metadata=None) -> dict:
        """Render ``loaded`` (same scene, any camera) and write its files.

        Parameters
        ----------
        loaded : render.config.LoadedConfig
            This frame's config (camera and sensor may differ from the one
            the scene was loaded with).
        out_dir : pathlib.Path
            Folder for the files (created).
        stem : str
            File name stem.
        frame_index : int
            Seeds derive from ``(seed, frame_index)``.
        progress : callable, optional
            ``progress(done_spp, spp)`` after each render pass.
        extra_metadata : dict, optional
            Merged into the JSON (a dataset's sampled values).

        Returns
        -------
        dict
            ``files`` (name -> path), ``metadata``, ``timings_s``, and the
            arrays ``radiance`` (H, W, 3) and ``ground_truth`` (see
            :meth:`render.engine.renderer.Renderer.ground_truth`).
        """
        cfg, cam = loaded.cfg, loaded.camera
        timings = {}
        seeds = FrameSeeds(cfg.seed, frame_index)
        exposure, line_time = self.shutter(loaded)
        self.renderer.set_camera(cam, exposure, line_time)
        auto_info = None
        if cfg.sensor is not None and cfg.sensor.exposure_s == "auto" and self.renderer.timed:
            loaded, auto_info = self._fix_auto_exposure(loaded, seeds)
            self.renderer.set_camera(cam, *self.shutter(loaded))

        t0 = time.perf_counter()
        passes = self.renderer.pass_counts(cfg.render.spp)
        radiance = self.renderer.render_beauty(passes, seeds.mitsuba(len(passes)), progress)
        timings["render"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        gt = self.renderer.ground_truth()
        timings["ground_truth"] = time.perf_counter() - t0

        meta = {
            "camera": cam.to_json(),
            "sensor": None,
            "seed": cfg.seed,
            "frame_index": frame_index,
            "frame_seed": seeds.frame_seed,
            "render": {"spp": sum(passes), "spp_requested": cfg.render.spp, "passes": passes, "pass_seeds": seeds.mitsuba(len(passes)),
                       "max_depth": cfg.render.max_depth, "variant": cfg.render.variant,
                       "sampler": cfg.render.sampler, "threads": cfg.render.threads,
                       **self.renderer.slice_metadata()},
            "scene": {"file": cfg.scene.file, "objects": self.renderer.object_names},
        }
        from .engine.setup import versions

        meta["versions"] = versions()
        if extra_metadata:
            meta.update(extra_metadata)

        t0 = time.perf_counter()
        display, sensor_frame = self._display_image(loaded, radiance, seeds, meta)
        if auto_info is not None:
            meta["sensor"]["auto_exposure"] = auto_info
        timings["sensor_isp"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        files = write_frame(Path(out_dir), stem, cfg.outputs, radiance, gt, display, meta, sensor_frame)
        timings["write"] = time.perf_counter() - t0
        return {"files": files, "metadata": meta, "timings_s": timings, "radiance": radiance, "ground_truth": gt}

    #: samples per pixel of the preview that sets an automatic exposure for a moving camera
    AUTO_EXPOSURE_PREVIEW_SPP = 4

    def _fix_auto_exposure(self, loaded, seeds):
        """Choose ``exposure_s = "auto"`` before the render when ray times depend on it.

        With camera motion, moving objects or a rolling shutter the exposure
        spreads the rays' times (motion blur), so it must be known before
        rendering: a short preview (pose at each row's start) gives the
        signal, :func:`render.sensor.exposure.auto_exposure` the exposure.

        Returns
        -------
        loaded : LoadedConfig
            A copy whose ``sensor.exposure_s`` is the chosen value.
        info : dict
            The auto-exposure record, with ``preview_spp``.
        """
        import copy

        from .sensor.channels import channels_for
        from .sensor.exposure import auto_exposure
        from .sensor.model import photon_rates

        cfg = loaded.cfg
        counts = self.renderer.pass_counts(self.AUTO_EXPOSURE_PREVIEW_SPP)
        preview = self.renderer.render_beauty(counts, seeds.mitsuba(len(counts)))
        rate = photon_rates(preview, loaded.camera, cfg.sensor, channels_for(cfg))[0]
        exposure_s, info = auto_exposure(rate * cfg.sensor.quantum_efficiency, cfg.sensor)
        fixed = copy.copy(loaded)
        fixed.cfg = cfg.model_copy(update={"sensor": cfg.sensor.model_copy(update={"exposure_s": exposure_s})})
        return fixed, dict(info, chosen_exposure_s=exposure_s, preview_spp=sum(counts))

    def _display_image(self, loaded, radiance, seeds, meta):
        """The 8-bit sRGB image and the raw :class:`~render.sensor.model.SensorFrame`.

        Without a ``[sensor]`` table the PNG encodes the clean radiance and
        the frame is ``None``. With one, the radiance goes through the sensor
        (temporal noise from the frame's seed) and the ISP; ``meta`` gets
        the ``sensor`` and ``isp`` records.
        """
        from .isp.encode import srgb_8bit

        cfg = loaded.cfg
        if cfg.sensor is None:
            return srgb_8bit(radiance), None
        from .isp.pipeline import develop
        from .sensor.channels import channels_for
        from .sensor.model import simulate

        channels = channels_for(cfg)
        frame = simulate(radiance, loaded.camera, cfg.sensor, seeds.noise_rng(), channels)
        linear, isp_info = develop(frame, cfg.isp, channels)
        meta["sensor"] = frame.metadata
        meta["isp"] = isp_info
        return srgb_8bit(linear), frame


def write_frame(out_dir: Path, stem: str, outputs, radiance, gt, display, meta, sensor_frame=None) -> dict:
    """Write the enabled outputs of one frame, each atomically; JSON last.

    ``sensor_frame`` (a :class:`~render.sensor.model.SensorFrame`, with a
    ``[sensor]`` table) adds ``<stem>_raw.tiff`` (uint16 mosaic in DN, black
    level included) and, with ``outputs.dng``, ``<stem>.dng``.

    The JSON holds no timings, so the same config and seed give the same files.
    """
    from .io.metadata import write_json

    files = {}
    if outputs.exr:
        from .io.exr import write_exr

        ch = {"R": radiance[..., 0], "G": radiance[..., 1], "B": radiance[..., 2], "Z": gt["Z"],
              "distance.T": gt["distance"], "normal.X": gt["normal"][..., 0], "normal.Y": gt["normal"][..., 1],
              "normal.Z": gt["normal"][..., 2], "mask.ID": gt["id"]}
        files["exr"] = out_dir / f"{stem}.exr"
        write_exr(files["exr"], ch)
    if outputs.png:
        from .io.images import write_png

        files["png"] = out_dir / f"{stem}.png"
        write_png(files["png"], display)
    if sensor_frame is not None and outputs.raw:
        from .io.images import write_tiff

        files["raw"] = out_dir / f"{stem}_raw.tiff"
        write_tiff(files["raw"], sensor_frame.raw)
    if sensor_frame is not None and outputs.dng:
        from .io.dng import write_dng

        isp = meta["isp"]
        files["dng"] = out_dir / f"{stem}.dng"
        write_dng(files["dng"], sensor_frame.raw, sensor_frame.pattern, sensor_frame.black_level_dn,
                  sensor_frame.white_level_dn, isp["xyz_to_camera"], isp["as_shot_neutral"])
    if outputs.metadata:
        files["json"] = out_dir / f"{stem}.json"
        meta = dict(meta, files={k: p.name for k, p in files.items()})
        write_json(files["json"], meta)
    return files


def render_frame(loaded, out_dir, stem=None, progress=None) -> dict:
    """Render one config into ``out_dir`` (see :meth:`FrameRenderer.render`)."""
    t0 = time.perf_counter()
    fr = FrameRenderer(loaded)
    from .isp.encode import prefetch_colour, thresholds_cached

    if loaded.cfg.sensor is not None or loaded.cfg.outputs.png and not thresholds_cached():
        prefetch_colour()  # demosaicing (or a first encoding) imports colour-science: overlap it with the render
    result = fr.render(loaded, out_dir, stem or loaded.name, 0, progress)
    result["timings_s"] = {"load": fr.load_s, **result["timings_s"], "total": time.perf_counter() - t0}
    return result
