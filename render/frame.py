"""One frame from config to arrays to files: render, ground truth, sensor, ISP, outputs.

:class:`FramePipeline` loads a scene once (an :class:`~render.engine.core.Engine`)
and turns configs of that scene into :class:`Frame` objects; datasets call
:meth:`FramePipeline.frame` again and again. :func:`write_frame` writes a
frame's files. :func:`render.api.render_frame` is both for one frame.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Optional

import numpy as np

from .engine.core import Engine
from .engine.kernel import KernelSpec
from .scene.mitsuba_xml import integrator_used
from .seeds import FrameSeeds

if TYPE_CHECKING:
    from .config import LoadedConfig


@dataclass
class Frame:
    """A rendered frame: arrays and metadata, before anything is written.

    Attributes
    ----------
    name : str
        The config's name (the default output folder and file stem).
    radiance : ndarray (H, W, 3) float32
        Linear radiance (W m^-2 sr^-1 per channel band; see docs/sensor.md).
    ground_truth : dict of ndarray
        ``Z`` planar depth (m, +inf background), ``distance`` ray length (m),
        ``normal`` (H, W, 3) world-space unit normals, ``id`` uint32
        instance ids (0 background), ``position`` (H, W, 3) world hit points;
        with our scene format ``amodal`` (N, H, W) bool, each object alone
        (:meth:`render.engine.core.Engine.amodal_masks`).
    image : ndarray (H, W, 3) uint8
        The developed sRGB image (ISP output, or the clean radiance encoded
        when there is no ``[sensor]``): what the PNG holds.
    raw : ndarray (H, W) uint16 or None
        The Bayer mosaic in DN, black level included (``None`` without a sensor).
    metadata : dict
        What the frame's JSON holds (``camera``, ``sensor``, ``render``, ...).
    outputs : render.io.config.OutputsCfg
        Which files :func:`write_frame` writes.
    sensor : render.sensor.model.SensorFrame or None
        The read-out exposure (black and white levels, CFA) for the DNG.
    mc_error : ndarray (H, W, 3) float32 or None
        Per-pixel Monte Carlo standard error of ``radiance`` (``render.spp = "auto"``).
    denoised : ndarray (H, W, 3) uint8 or None
        ``outputs.denoise``: the 8-bit sRGB preview denoised from the linear
        image ``image`` encodes (render.isp.denoise); nothing else uses it.
    timings_s : dict of float
        Seconds per stage (not written into any file).
    """

    name: str
    radiance: np.ndarray
    ground_truth: dict
    image: np.ndarray
    raw: Optional[np.ndarray]
    metadata: dict
    outputs: object
    sensor: object = None
    mc_error: Optional[np.ndarray] = None
    denoised: Optional[np.ndarray] = None
    timings_s: dict = field(default_factory=dict)


#: a board point is visible when the chief ray through its projection first hits
#: the board within this fraction of the ray's length from the point
BOARD_HIT_TOLERANCE = 1e-3


def board_labels(scene, cam, engine, time_s: float = 0.0) -> Optional[dict]:
    """The ``"boards"`` block of a frame's JSON, or ``None`` when the scene has no board.

    Every labelled point of every board object (chessboard inner corners,
    ChArUco corners, circle centres; :mod:`render.scene.boards`), in the
    board frame and projected through the full camera model
    (:meth:`render.camera.model.CameraModel.project`), at ``time_s`` (the
    frame's start: the pose ``project`` uses).

    A point is ``visible`` when it is inside the image (``-0.5 <= u <=
    W - 0.5`` and likewise v: within the outer edges of the edge pixels)
    and the chief ray through its projection (the same ray generator as the
    render, :func:`render.engine.probe.first_hits`) first hits the board
    itself, on its printed side, within :data:`BOARD_HIT_TOLERANCE` of the
    ray's length from the point. Anything else in front of it (another
    object), the board seen from behind, a point behind the camera or
    outside it are not visible.

    Parameters
    ----------
    scene : render.scene.description.Scene
        The frame's scene (its objects' poses for this frame).
    cam : render.camera.model.CameraModel
    engine : render.engine.core.Engine
        The loaded scene, posed like ``scene``, camera ``cam``.
    time_s : float
        Seconds since the frame's start.

    Returns
    -------
    dict or None
        ``{object name: {"shape", "instance_id", "board_to_world" (4x4),
        "points_3d" (N x 3, m), "points_2d" (N x 2, px; null where the
        model has no image of the point), "ids", "in_image", "visible"}}``.
    """
    from .scene import boards

    objects = [(iid, obj) for iid, obj in enumerate(scene.objects, start=1) if boards.is_board(obj)]
    if not objects:
        return None
    per_board = []
    for iid, obj in objects:
        world = boards.points_world(obj, time_s)
        with np.errstate(all="ignore"):
            uv = cam.project(world)
        finite = np.all(np.isfinite(uv), axis=1)
        inside = finite & (uv[:, 0] >= -0.5) & (uv[:, 0] <= cam.width - 0.5) & (uv[:, 1] >= -0.5) & (uv[:, 1] <= cam.height - 0.5)
        per_board.append((iid, obj, world, uv, inside))
    probe = np.concatenate([uv[inside] for _, _, _, uv, inside in per_board])
    hits = None
    if len(probe):
        from .engine.probe import first_hits

        hits = first_hits(engine, probe, time_s)
    out, start = {}, 0
    for iid, obj, world, uv, inside in per_board:
        visible = np.zeros(len(world), bool)
        n = int(inside.sum())
        if n:
            sl = slice(start, start + n)
            start += n
            to_world = boards.board_to_world(obj, time_s)
            printed_normal = -to_world[:3, 2]  # the board frame's z points into the board
            length = np.linalg.norm(world[inside] - hits.origin[sl], axis=1)
            with np.errstate(invalid="ignore"):
                near = np.linalg.norm(hits.point[sl] - world[inside], axis=1) <= BOARD_HIT_TOLERANCE * length
            facing = hits.direction[sl] @ printed_normal < 0
            visible[inside] = (hits.instance_id[sl] == iid) & near & facing
        out[obj.name] = {
            "shape": obj.shape,
            "instance_id": iid,
            "board_to_world": boards.board_to_world(obj, time_s).tolist(),
            "points_3d": boards.points_3d(obj).tolist(),
            "points_2d": [[float(a), float(b)] if ok else None for (a, b), ok in zip(uv, np.all(np.isfinite(uv), axis=1))],
            "ids": [int(k) for k in boards.ids(obj)],
            "in_image": inside.tolist(),
            "visible": visible.tolist(),
        }
    return out


def diffraction_on(cfg) -> bool:
    """``camera.lens.diffraction`` of a validated config (the sensor stage convolves with the aperture's PSF)."""
    return cfg.camera.lens is not None and cfg.camera.lens.diffraction


def film_weights(spec: KernelSpec) -> Optional[tuple[np.ndarray, np.ndarray]]:
    """``(wavelengths_nm, weights (3, n))`` of the spectral film a spec compiles, or ``None``."""
    if not spec.spectral_film:
        return None
    from .sensor.channels import load_sensitivities

    sens = load_sensitivities(spec.sensitivities)
    return sens.wavelengths_nm, sens.film_weights()


def open_engine(loaded: LoadedConfig, spec: Optional[KernelSpec] = None, own_materials: Optional[dict] = None) -> Engine:
    """Load the scene of ``loaded`` with the kernel of ``spec`` (default: this frame's own; ``own_materials``: :class:`Engine`'s)."""
    spec = spec if spec is not None else KernelSpec.of(loaded)
    return Engine(loaded, spec, film_weights(spec), own_materials)


class FramePipeline:
    """A loaded scene plus everything needed to turn renders into frames.

    Parameters
    ----------
    loaded : render.config.LoadedConfig
        The frame config (the scene is loaded from it once).
    spec : KernelSpec, optional
        The kernel to compile; a dataset passes one covering all its frames.
    own_materials : dict, optional
        Asset objects whose materials a dataset sets per frame (:class:`render.engine.core.Engine`).
    """

    #: samples per pixel of the preview that sets an automatic exposure for a moving camera
    AUTO_EXPOSURE_PREVIEW_SPP = 4

    def __init__(self, loaded, spec: Optional[KernelSpec] = None, own_materials: Optional[dict] = None):
        t0 = time.perf_counter()
        self.engine = open_engine(loaded, spec, own_materials)
        self.load_s = time.perf_counter() - t0

    def frame(self, loaded: LoadedConfig, frame_index: int = 0, progress: Optional[Callable[[int, int], None]] = None,
              extra_metadata: Optional[dict] = None, camera_index: int = 0) -> Frame:
        """Render ``loaded`` (same scene, any camera the kernel admits) into a :class:`Frame`.

        Parameters
        ----------
        loaded : render.config.LoadedConfig
            This frame's config (camera and sensor may differ from the one
            the scene was loaded with).
        frame_index : int
            Seeds derive from ``(seed, frame_index)``.
        progress : callable, optional
            ``progress(done, total)`` after each rendered tile.
        extra_metadata : dict, optional
            Merged into the metadata (a dataset's sampled values).
        camera_index : int
            The camera of a rig: its seeds (:class:`~render.seeds.FrameSeeds`).
        """
        cfg, cam = loaded.cfg, loaded.camera
        engine = self.engine
        timings = {}
        seeds = FrameSeeds(cfg.seed, frame_index, camera_index)
        engine.set_camera(cam, loaded.exposure_s, loaded.line_time_s)
        auto_info = None
        if cfg.sensor is not None and cfg.sensor.exposure_s == "auto" and engine.timed:
            loaded, auto_info = self._fix_auto_exposure(loaded, seeds)
            engine.set_camera(cam, loaded.exposure_s, loaded.line_time_s)

        t0 = time.perf_counter()
        mc_error = None
        if cfg.render.spp == "auto":
            from .auto_spp import render_auto

            radiance, mc_error, sampling = render_auto(engine, loaded, seeds, progress)
        else:
            passes = engine.pass_counts(cfg.render.spp)
            radiance = engine.radiance(passes, seeds.mitsuba(len(passes)), progress)
            sampling = {"spp_used": sum(passes), "passes": passes, "pass_seeds": seeds.mitsuba(len(passes)),
                        "mc_noise_ratio_achieved": None, "mc_coverage_achieved": None}
        timings["render"] = time.perf_counter() - t0
        if cam.ghost_rays:  # point and spot lights' images and ghosts through the lens: a pass of its own (docs/lenses.md)
            t0 = time.perf_counter()
            radiance = radiance + engine.ghosts(seeds.ghost_rng())
            timings["ghosts"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        gt = engine.ground_truth(albedo=cfg.outputs.denoise)  # the albedo only as the denoiser's guide
        board_block = board_labels(loaded.scene, cam, engine) if loaded.scene is not None else None
        object_block = None
        if loaded.scene is not None:
            from .labels.objects import objects_block

            gt["amodal"] = engine.amodal_masks()
            object_block = objects_block(loaded.scene, cam, gt["id"], gt["amodal"])
        elif loaded.xml is not None:  # poses from the file's transforms; no amodal masks (docs/ground_truth.md)
            from .labels.objects import xml_objects_block

            object_block = xml_objects_block(loaded.xml.objects, cam, gt["id"])
        timings["ground_truth"] = time.perf_counter() - t0

        integrator, integrator_source, max_depth = integrator_used(loaded.xml, cfg.render.max_depth, "max_depth" in cfg.render.model_fields_set)
        meta = {
            "camera": cam.to_json(),
            "sensor": None,
            "seed": cfg.seed,
            "frame_index": frame_index,
            "frame_seed": seeds.frame_seed,
            "render": {"spp": sampling["spp_used"], "spp_requested": cfg.render.spp, **sampling,
                       "max_depth": max_depth, "integrator": integrator, "integrator_source": integrator_source,
                       "variant": cfg.render.variant,
                       "sampler": cfg.render.sampler, "threads": cfg.render.threads, "threads_used": engine.threads_used,
                       "memory_gb": cfg.render.memory_gb,
                       "tiles": {"size": [engine.spec.tiles.width, engine.spec.tiles.height], "count": engine.spec.tiles.count},
                       **engine.slice_metadata()},
            "scene": {"file": cfg.scene.file, "objects": engine.object_names,
                      **({"camera_from_scene": True} if cfg.camera.from_scene else {})},
        }
        if cam.ghost_rays:  # docs/lenses.md, "Ghosts and flare"
            meta["render"]["ghosts"] = {"rays_per_path": cam.ghost_rays, "lights": len(engine.ghost_lights())}  # no timing: same files
        if board_block is not None:
            meta["boards"] = board_block
        if object_block is not None:
            meta["objects"] = object_block
        from .engine.setup import versions
        from .version import __version__

        # the package's version from the package itself: importlib.metadata would scan every installed distribution
        meta["versions"] = {"package": __version__, **versions()}
        if extra_metadata:
            meta.update(extra_metadata)

        t0 = time.perf_counter()
        linear, sensor_frame = self._develop(loaded, radiance, seeds, meta)
        from .isp.encode import srgb_8bit

        image = srgb_8bit(linear)
        if auto_info is not None:
            meta["sensor"]["auto_exposure"] = auto_info
        timings["sensor_isp"] = time.perf_counter() - t0
        denoised = None
        if cfg.outputs.denoise:
            from .isp.denoise import denoise

            t0 = time.perf_counter()
            clean, record = denoise(linear, gt.pop("albedo", None), gt["normal"])
            denoised = srgb_8bit(clean)
            meta["denoise"] = dict(record, input="radiance" if cfg.sensor is None else "developed image (linear, before the sRGB encoding)")
            timings["denoise"] = time.perf_counter() - t0
        return Frame(name=loaded.name, radiance=radiance, ground_truth=gt, image=image, mc_error=mc_error, denoised=denoised,
                     raw=sensor_frame.raw if sensor_frame is not None else None, metadata=meta,
                     outputs=cfg.outputs, sensor=sensor_frame, timings_s=timings)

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
        from .sensor.channels import channels_for
        from .sensor.exposure import auto_exposure
        from .sensor.model import diffraction_psfs, photon_rates

        cfg = loaded.cfg
        counts = self.engine.pass_counts(self.AUTO_EXPOSURE_PREVIEW_SPP)
        preview = self.engine.radiance(counts, seeds.mitsuba(len(counts)))
        channels = channels_for(cfg)
        psfs = diffraction_psfs(loaded.camera, cfg.sensor, channels) if diffraction_on(cfg) else None
        rate = photon_rates(preview, loaded.camera, cfg.sensor, channels, psfs)[0]
        exposure_s, info = auto_exposure(rate * cfg.sensor.quantum_efficiency, cfg.sensor)
        return loaded.with_exposure(exposure_s), dict(info, chosen_exposure_s=exposure_s, preview_spp=sum(counts))

    def _develop(self, loaded, radiance, seeds, meta):
        """The linear image the PNG encodes and the raw :class:`~render.sensor.model.SensorFrame`.

        Without a ``[sensor]`` table the PNG encodes the clean radiance and
        the frame is ``None``. With one, the radiance goes through the sensor
        (temporal noise from the frame's seed) and the ISP; ``meta`` gets
        the ``sensor`` and ``isp`` records.
        """
        cfg = loaded.cfg
        if cfg.sensor is None:
            return radiance, None
        from .isp.pipeline import develop
        from .sensor.channels import channels_for
        from .sensor.model import simulate

        channels = channels_for(cfg)
        sensor_frame = simulate(radiance, loaded.camera, cfg.sensor, seeds.noise_rng(), channels, with_diffraction=diffraction_on(cfg))
        linear, isp_info = develop(sensor_frame, cfg.isp, channels)
        meta["sensor"] = sensor_frame.metadata
        meta["isp"] = isp_info
        return linear, sensor_frame


def write_frame(frame: Frame, folder: str | Path, stem: Optional[str] = None) -> dict:
    """Write the enabled outputs of one frame, each atomically; JSON last.

    Parameters
    ----------
    frame : Frame
    folder : path-like
        Created if missing.
    stem : str, optional
        File name stem (default: the frame's ``name``).

    Returns
    -------
    dict of pathlib.Path
        ``exr``, ``png``, ``raw`` (``<stem>_raw.tiff``, uint16 mosaic in DN,
        black level included), ``dng``, ``mask_<id>`` (``masks/<stem>_<id>.png``,
        id with 6 digits: each object alone, 255 where it is, with
        ``outputs.object_masks``), ``denoised_png`` (``<stem>_denoised.png``,
        with ``outputs.denoise``) and ``json``, as enabled by
        ``frame.outputs`` (raw and DNG need a sensor). The JSON holds no
        timings, so the same config and seed give the same files.
    """
    from .io.metadata import write_json

    out_dir, stem, outputs = Path(folder), stem or frame.name, frame.outputs
    radiance, gt, meta = frame.radiance, frame.ground_truth, frame.metadata
    files = {}
    if outputs.exr:
        from .io.exr import write_exr

        ch = {"R": radiance[..., 0], "G": radiance[..., 1], "B": radiance[..., 2], "Z": gt["Z"],
              "distance.T": gt["distance"], "normal.X": gt["normal"][..., 0], "normal.Y": gt["normal"][..., 1],
              "normal.Z": gt["normal"][..., 2], "mask.ID": gt["id"]}
        if outputs.disparity and "disparity" in gt:
            ch["disparity"] = gt["disparity"]
        if outputs.flow and "flow_fw" in gt:  # a sequence's optical flow (render.sequence.flow)
            for d in ("fw", "bw"):
                ch.update({f"flow_{d}.X": gt[f"flow_{d}"][..., 0], f"flow_{d}.Y": gt[f"flow_{d}"][..., 1], f"occlusion_{d}": gt[f"occlusion_{d}"]})
            ch.update({f"scene_flow.{c}": gt["scene_flow"][..., i] for i, c in enumerate("XYZ")})
        if outputs.mc_error and frame.mc_error is not None:
            ch.update({f"mc_error.{c}": frame.mc_error[..., i] for i, c in enumerate("RGB")})
        files["exr"] = out_dir / f"{stem}.exr"
        write_exr(files["exr"], ch, threads=meta["render"]["threads_used"])  # the render's CPUs (render.threads, a worker's share)
    if outputs.png:
        from .io.images import write_png

        files["png"] = out_dir / f"{stem}.png"
        write_png(files["png"], frame.image)
    if frame.denoised is not None:
        from .io.images import write_png

        files["denoised_png"] = out_dir / f"{stem}_denoised.png"
        write_png(files["denoised_png"], frame.denoised)
        meta = dict(meta, denoise=dict(meta["denoise"], file=files["denoised_png"].name))
    if frame.sensor is not None and outputs.raw:
        from .io.images import write_tiff

        files["raw"] = out_dir / f"{stem}_raw.tiff"
        write_tiff(files["raw"], frame.raw)
    if outputs.object_masks and "amodal" in gt:
        from .io.images import write_png
        from .labels.masks import png

        for iid, alone in enumerate(gt["amodal"], start=1):
            files[f"mask_{iid:06d}"] = out_dir / "masks" / f"{stem}_{iid:06d}.png"
            write_png(files[f"mask_{iid:06d}"], png(alone))
    if frame.sensor is not None and outputs.dng:
        from .io.dng import write_dng

        s, isp = frame.sensor, meta["isp"]
        files["dng"] = out_dir / f"{stem}.dng"
        write_dng(files["dng"], s.raw, s.pattern, s.black_level_dn, s.white_level_dn, isp["xyz_to_camera"], isp["as_shot_neutral"])
    if outputs.metadata:
        files["json"] = out_dir / f"{stem}.json"
        write_json(files["json"], dict(meta, files={k: p.relative_to(out_dir).as_posix() for k, p in files.items()}))
    return files
