"""Render one frame of a dataset: the scene is loaded once per process.

:func:`frame_job` is what every runner calls (in this process, in a local
worker process or on a Dask worker). The first frame a process renders loads
the scene, always as frame 0 shows it; then every frame changes only data:
the camera through :meth:`~render.engine.core.Engine.set_camera`,
the varied objects through :meth:`~render.engine.core.Engine.set_objects`
and a ``[placement]``'s objects on the pool of instances loaded for them
(:mod:`render.dataset.placed`): ``dr.opaque`` and ``mi.traverse`` values,
so no kernel is compiled again.
Setting the varied objects in every frame, from the same load-time scene,
makes a frame's scene (down to the last bit of a re-posed mesh vertex)
independent of the frames the worker rendered before. After
``recycle_after`` frames a long-lived process drops its scene and loads it
anew, so memory cannot grow without bound.
"""

from __future__ import annotations

import gc
import hashlib
import shutil
import tempfile
import threading
import time
from pathlib import Path
from typing import TYPE_CHECKING

from ..frame import write_frame
from ..io.atomic import all_or_nothing
from ..labels.bop import write_masks
from . import views
from .exporters import depth_png_mm
from .placed import arrange
from .placed_materials import apply as apply_materials
from .plan import stem as frame_stem

if TYPE_CHECKING:
    from .plan import DatasetPlan

_lock = threading.Lock()  # one render at a time per process (Dask may run several tasks in threads)
_state = None  # the loaded scene of this process


class _State:
    """A process's loaded scene: for which dataset, and how many frames it rendered."""

    def __init__(self, plan, threads):
        from ..engine.setup import set_default_threads
        from ..frame import FramePipeline

        _, loaded = plan.frame(0)
        if plan.placement is not None:  # the pool of placed assets' instances, parked until a frame shows them
            loaded = loaded.with_scene(plan.placement.load_scene(loaded.scene))
        self.fingerprint = plan.fingerprint
        # a local worker's share of the CPUs, set before the first scene loads: Embree must never
        # see the thread pool change under it (the metadata keeps the config's value)
        set_default_threads(threads)
        # one loaded scene per camera (a rig's cameras differ in size and model: kernels of their own)
        per_camera = [c.loaded for c in loaded.rig] if loaded.rig else [loaded]
        # the slots of a placed group whose materials vary: meshes and BSDFs of their own
        own = plan.placed_materials.load if plan.placed_materials is not None else None
        self.pipelines = [FramePipeline(cam, spec, own) for cam, spec in zip(per_camera, plan.kernels)]
        self.frames = 0


def _renderer(plan, threads, recycle_after):
    global _state
    if _state is not None and (_state.fingerprint != plan.fingerprint or recycle_after and _state.frames >= recycle_after):
        _state = None
        gc.collect()
    if _state is None:
        _state = _State(plan, threads)
    return _state


def _scratch() -> str | None:
    """Where a Dask worker puts a frame's files before sending them: its own local directory.

    Dask removes the directory of a worker that died (a SIGKILL mid-frame),
    so nothing is left behind in the system's temporary folder.
    """
    try:
        from distributed import get_worker

        return get_worker().local_directory
    except (ImportError, ValueError, AttributeError):  # not on a Dask worker
        return None


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def frame_job(plan: DatasetPlan, index: int, out_root: str | Path | None = None, threads: int | None = None,
              recycle_after: int | None = None) -> dict:
    """Render frame ``index`` of ``plan`` and write its files.

    Parameters
    ----------
    plan : render.dataset.plan.DatasetPlan
    index : int
        Frame number.
    out_root : str or pathlib.Path, optional
        The dataset folder (files go to ``frames/`` and ``depth/``). ``None``
        (a Dask worker that may not share the client's disk): the files are
        written to a private temporary folder and returned as bytes.
    threads : int, optional
        Dr.Jit threads for this process (``None``: the config's ``render.threads``).
    recycle_after : int, optional
        Reload the scene after this many frames (``None``: never).

    Returns
    -------
    dict
        The frame's manifest record (``stem``, ``frame_index``, ``seed``,
        ``frame_seed``, ``sampled``, ``files`` with sha256, ``camera``, or
        for a rig ``cameras`` by name and ``files`` keyed
        ``"<camera>.<kind>"`` under ``frames/<camera>/``, ``depth/<camera>/``;
        ``seconds``), plus ``data`` (relative path -> bytes) when
        ``out_root`` is ``None``.
    """
    with _lock:
        t0 = time.perf_counter()
        state = _renderer(plan, threads, recycle_after)  # first: the engine started (LLVM checked, Dr.Jit's threads set)
        from ..camera.lens.system import ray_test
        from ..engine import pupil_search

        with ray_test(pupil_search.passes, pupil_search.BAND):  # a real lens's new f-number or focus: its search compiled
            values, loaded = plan.frame(index)
        scene = loaded.scene
        for pipeline in state.pipelines:
            if plan.varying_objects:
                pipeline.engine.set_objects(
                    {iid: (scene.objects[iid - 1], scene.material_of(scene.objects[iid - 1])) for iid in plan.varying_objects})
            if plan.varying_lights:
                pipeline.engine.set_lights({index: scene.lights[index] for index in plan.varying_lights})
        arranged = None
        if plan.placement is not None:  # placed from the frame's seed, shown on the pool: the frame's scene gains its objects
            arranged = arrange(plan.placement, loaded, plan.seed, index, [p.engine for p in state.pipelines])
            loaded = arranged.loaded
        drawn = {}
        if arranged is not None and plan.placed_materials is not None:  # drawn per placed object, set on its slot
            drawn = apply_materials(plan.placed_materials, plan.seed, index, arranged.shown, [p.engine for p in state.pipelines])
        view = None
        if views.view_of(plan.dataset) is not None:  # the camera's pose is the first try that sees the target
            view = views.choose(plan, index, values, state.pipelines[0].engine)
            values, loaded = view.values, view.loaded if arranged is None else view.loaded.with_scene(loaded.scene)
        values = {**values, **drawn}
        root = Path(out_root) if out_root is not None else Path(tempfile.mkdtemp(prefix="render-frame-", dir=_scratch()))
        try:
            stem = frame_stem(index)
            extra = plan.metadata(index, values)
            if view is not None:
                extra["dataset"]["view"] = view.info
            if arranged is not None:
                extra["placement"] = arranged.report
            cameras = [(c.name, c.loaded) for c in loaded.rig] if loaded.rig else [(None, loaded)]
            files, described = {}, {}
            with all_or_nothing():  # a write that fails (a full disk) leaves none of the frame's files
                for i, ((name, cam), pipeline) in enumerate(zip(cameras, state.pipelines)):
                    frame = plan.render(pipeline, cam, index, i, extra)
                    sub = f"/{name}" if name else ""
                    written = write_frame(frame, root / f"frames{sub}", stem)
                    written["depth"] = root / f"depth{sub}" / f"{stem}.png"
                    depth_png_mm(written["depth"], frame.ground_truth["Z"])
                    if frame.outputs.object_masks and "amodal" in frame.ground_truth:  # BOP's masks of every object
                        written.update(write_masks(root / f"mask{sub}", root / f"mask_visib{sub}", index, frame.ground_truth["id"], frame.ground_truth["amodal"]))
                    written.update(plan.write_extra(frame, root, stem))
                    files.update({f"{name}.{kind}" if name else kind: p for kind, p in written.items()})
                    described[name] = {k: frame.metadata["camera"][k] for k in ("model", "width", "height", "K", "dist", "R", "t")}
                    if i == 0:
                        frame_seed = frame.metadata["frame_seed"]
            state.frames += 1
            record = {
                "stem": stem,
                "frame_index": index,
                "seed": plan.seed,
                "frame_seed": frame_seed,
                "sampled": values,
                "files": {kind: {"path": p.relative_to(root).as_posix(), "sha256": _sha256(p)} for kind, p in files.items()},
            }
            if loaded.rig:  # files are keyed "<camera>.<kind>"
                record["cameras"] = described
            else:
                record["camera"] = described[None]
            if out_root is None:
                record["data"] = {p.relative_to(root).as_posix(): p.read_bytes() for p in files.values()}
            record["seconds"] = round(time.perf_counter() - t0, 3)
            return record
        finally:
            if out_root is None:
                shutil.rmtree(root, ignore_errors=True)
