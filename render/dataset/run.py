"""``render dataset``: plan, resume, render what is missing, export.

The coordinator (this process) is the only writer of ``manifest.jsonl`` and
the exports among its workers; workers write a frame's files (or, on Dask,
send them back), and the frame's manifest line follows once they are all on
disk. Other coordinators may work on the same folder at the same time
(:class:`SharedWork`, and the locks described in
:mod:`render.dataset.folder`): each renders only the frames it claimed, and
each waits until every frame is finished (taking over the frames of one
that died) before it writes the exports from the whole manifest.
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import DiskError
from .folder import Claims, DatasetFolder
from .plan import DatasetPlan, plan_dataset, stem
from .runners import RECYCLE_AFTER_FRAMES, RETRIES, Work, make_executor, run_frames


@dataclass
class Summary:
    """What a run did.

    Attributes
    ----------
    name : str
    out : pathlib.Path
    frames : int
        Frames in the dataset.
    rendered, skipped : int
        Frames rendered by this run; frames already finished before it.
    by_others : int
        Frames that other processes on the same folder finished during this run.
    failed : dict of int -> str
        Frame index -> the last error, for frames that failed every attempt.
    attempts : int
        Attempts per frame before it counts as failed.
    seconds : float
        Wall time of the run.
    notes : list of str
    kind : str
        What was made: "dataset", or "sequence" (render.sequence).
    """

    name: str
    out: Path
    frames: int
    rendered: int = 0
    skipped: int = 0
    by_others: int = 0
    failed: dict = field(default_factory=dict)
    attempts: int = RETRIES + 1
    seconds: float = 0.0
    notes: list = field(default_factory=list)
    kind: str = "dataset"

    def line(self) -> str:
        rate = self.rendered / self.seconds if self.seconds > 0 else 0.0
        failed = f", {len(self.failed)} FAILED" if self.failed else ""
        others = f", {self.by_others} by other processes" if self.by_others else ""
        return (f"render: {self.kind} {self.name}: {self.frames} frames ({self.rendered} rendered, {self.skipped} already done{others}{failed}) "
                f"in {self.seconds:.1f} s ({rate:.2f} frames/s) -> {self.out}/")

    def failure_lines(self) -> list[str]:
        """One line per failed frame, naming it."""
        return [f"render: frame {stem(i)} (dataset frame {i}) failed {self.attempts} times: {error}" for i, error in sorted(self.failed.items())]


def _bar(total: int, initial: int, name: str, quiet: bool):
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, unit="frame", desc=name, file=sys.stderr, disable=quiet, dynamic_ncols=True, smoothing=0.1)


class SharedWork(Work):
    """The unfinished frames of a folder that other processes may be working on too.

    :meth:`take` hands out a frame only once this process holds its claim
    and the manifest (read again after the claim) does not list it, so no
    frame is rendered twice. Frames held by others are looked at again on
    every call: when their process dies its claims are free and they are
    taken here. A frame this process gave up on (it failed every attempt) is
    not taken again by it.

    Parameters
    ----------
    folder : DatasetFolder
    claims : Claims
    finished : dict
        Index -> record of the finished frames; frames others finish are added.
    count : int
    on_others : callable, optional
        ``on_others(n)`` when other processes finished ``n`` more frames.
    """

    def __init__(self, folder: DatasetFolder, claims: Claims, finished: dict, count: int, on_others=None):
        import collections

        self.folder, self.claims, self.finished = folder, claims, finished
        self.todo = collections.deque(i for i in range(count) if i not in finished)
        self.given_up = set()
        self.by_others = 0
        self.on_others = on_others

    def _refresh(self) -> None:
        new = self.folder.refresh(self.finished)
        if new:
            self.by_others += len(new)
            if self.on_others:
                self.on_others(len(new))

    def take(self) -> int | None:
        self._refresh()
        for _ in range(len(self.todo)):
            index = self.todo.popleft()
            if index in self.finished or index in self.given_up:
                continue
            if not self.claims.take(index):
                self.todo.append(index)  # another process renders it: look again later
                continue
            self._refresh()  # it may have been finished just before we claimed it
            if index in self.finished:
                self.claims.release(index)
                continue
            return index
        return None

    def waiting(self) -> bool:
        self._refresh()
        self.todo = type(self.todo)(i for i in self.todo if i not in self.finished and i not in self.given_up)
        return bool(self.todo)

    def done(self, index: int) -> None:
        self.claims.release(index)

    def give_up(self, index: int) -> None:
        self.given_up.add(index)
        self.claims.release(index)


def _remove_frame_files(out: Path, record: dict) -> None:
    """Remove the files of a frame whose manifest line could not be written (we hold its claim)."""
    for f in record.get("files", {}).values():
        try:
            (out / f["path"]).unlink()
        except OSError:
            pass


def _refuse_bad_xml(plan: DatasetPlan) -> None:
    """Load a Mitsuba XML scene once here, as ``render check`` does, before anything is written.

    Only Mitsuba can judge an XML file's plugins, meshes and includes; left
    to the workers, a file it refuses fails every frame (exit 1, a folder
    of failures) instead of being refused as bad input (exit 2, nothing
    written). A dataset cannot vary the file, so frame 0 speaks for all.
    """
    loaded = plan.frame(0)[1]
    if loaded.xml is not None:
        from ..frame import open_engine

        open_engine(loaded.rig[0].loaded if loaded.rig else loaded)


def run_dataset(config: str | Path, out: Path | None, workers: int = 1, scheduler: str | None = None, overwrite: bool = False, quiet: bool = False,
                recycle_after: int = RECYCLE_AFTER_FRAMES, retries: int = RETRIES, plan: DatasetPlan | None = None) -> Summary:
    """Render (the missing frames of) the dataset of ``config`` into ``out``.

    Parameters
    ----------
    config : str or pathlib.Path
        A config with a ``[dataset]`` table.
    out : pathlib.Path or None
        The dataset folder; ``None``: ``outputs/<name>``.
    workers : int
        Local worker processes (1: render in this process).
    scheduler : str, optional
        Address of a Dask distributed scheduler (``tcp://host:8786``).
    overwrite : bool
        Replace a dataset made from another config.
    quiet : bool
        No progress bar.
    recycle_after : int
        Frames a worker process renders before it is replaced (this process
        and Dask workers reload their scene instead).
    retries : int
        Attempts after the first before a frame is reported as failed.
    plan : DatasetPlan, optional
        The frames, already planned from ``config`` (a sequence's,
        :func:`render.sequence.plan.plan_sequence`); default
        :func:`~render.dataset.plan.plan_dataset` of ``config``.

    Raises
    ------
    ConfigError
        Bad config or a folder made from another config (nothing is written).
    """
    t0 = time.perf_counter()
    plan = plan if plan is not None else plan_dataset(config)
    out = Path(out) if out is not None else Path("outputs") / plan.name
    folder = DatasetFolder(out)
    folder.check(plan, overwrite)
    _refuse_bad_xml(plan)
    executor = make_executor(workers, scheduler, recycle_after)
    new_folder = not out.exists()
    try:
        finished = folder.prepare(plan, overwrite)
    except BaseException as e:
        executor.close()
        folder.close()
        if isinstance(e, DiskError):
            if new_folder:  # nothing of ours is left in it: do not leave the folder either
                _remove_empty(out)
            e.hint = _RESUME_HINT
        raise
    summary = Summary(name=plan.name, out=out, frames=plan.count, skipped=len(finished), attempts=retries + 1)
    bar = _bar(plan.count, len(finished), plan.name, quiet)
    claims = Claims(out)
    work = SharedWork(folder, claims, finished, plan.count, on_others=bar.update)

    def on_result(record: dict) -> None:
        data = record.pop("data", None)
        try:
            if data is not None:
                folder.write_files(data)
            folder.append(record)
        except DiskError:
            _remove_frame_files(out, record)
            raise
        finished[record["frame_index"]] = record
        summary.rendered += 1
        bar.update(1)

    def on_failure(index: int, error: BaseException) -> None:
        summary.failed[index] = f"{type(error).__name__}: {error}"

    try:
        try:
            run_frames(executor, plan, work, out, on_result, on_failure, retries=retries, recycle_after=recycle_after)
        finally:
            bar.close()
            claims.release_all()
            claims.sweep()  # and .claims/ itself, unless another process still holds a frame
        with folder.locked():  # one process at a time writes the exports, from the whole manifest
            records = folder.finish(finished)
            from .exporters import write_exports

            summary.notes = write_exports(out, records, *(_models_scene(plan) if records else (None, ())))
            if plan.cameras:  # the rig's geometry is the same in every frame: its intrinsics and relative poses
                from ..io.metadata import write_json
                from ..rig import rig_json

                rig = rig_json(plan.frame(0)[1].rig)
                if not (out / "rig.json").is_file() or json.loads((out / "rig.json").read_text()) != json.loads(json.dumps(rig)):
                    write_json(out / "rig.json", rig)
    except DiskError as e:
        e.hint = _RESUME_HINT
        raise
    finally:
        folder.close()
    summary.by_others = work.by_others
    summary.seconds = time.perf_counter() - t0
    return summary


_RESUME_HINT = "nothing partial is left: free some space (or make the folder writable) and run the same command again to resume"


def _remove_empty(folder: Path) -> None:
    try:
        folder.rmdir()
    except OSError:
        pass


def _models_scene(plan) -> tuple:
    """The scene whose objects get BOP models (frame 0's, with every asset file a placement may place) and those that get none."""
    scene = plan.frame(0)[1].scene
    pool = getattr(plan, "placement", None)  # a sequence's plan has none
    return pool.models_scene(scene) if pool is not None and scene is not None else (scene, ())
