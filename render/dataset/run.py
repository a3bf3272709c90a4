"""``render dataset``: plan, resume, render what is missing, export.

The coordinator (this process) is the only writer of ``manifest.jsonl`` and
the exports; workers write a frame's files (or, on Dask, send them back),
and the frame's manifest line follows once they are all on disk.
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from .folder import DatasetFolder
from .plan import plan_dataset, stem
from .runners import RECYCLE_AFTER_FRAMES, RETRIES, make_executor, run_frames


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
    failed : dict of int -> str
        Frame index -> the last error, for frames that failed every attempt.
    attempts : int
        Attempts per frame before it counts as failed.
    seconds : float
        Wall time of the run.
    notes : list of str
    """

    name: str
    out: Path
    frames: int
    rendered: int = 0
    skipped: int = 0
    failed: dict = field(default_factory=dict)
    attempts: int = RETRIES + 1
    seconds: float = 0.0
    notes: list = field(default_factory=list)

    def line(self) -> str:
        rate = self.rendered / self.seconds if self.seconds > 0 else 0.0
        failed = f", {len(self.failed)} FAILED" if self.failed else ""
        return (f"render: dataset {self.name}: {self.frames} frames ({self.rendered} rendered, {self.skipped} already done{failed}) "
                f"in {self.seconds:.1f} s ({rate:.2f} frames/s) -> {self.out}/")

    def failure_lines(self) -> list[str]:
        """One line per failed frame, naming it."""
        return [f"render: frame {stem(i)} (dataset frame {i}) failed {self.attempts} times: {error}" for i, error in sorted(self.failed.items())]


def _bar(total: int, initial: int, name: str, quiet: bool):
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, unit="frame", desc=name, file=sys.stderr, disable=quiet, dynamic_ncols=True, smoothing=0.1)


def run_dataset(config: str | Path, out: Path | None, workers: int = 1, scheduler: str | None = None, overwrite: bool = False, quiet: bool = False,
                recycle_after: int = RECYCLE_AFTER_FRAMES, retries: int = RETRIES) -> Summary:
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

    Raises
    ------
    ConfigError
        Bad config or a folder made from another config (nothing is written).
    """
    t0 = time.perf_counter()
    plan = plan_dataset(config)
    out = Path(out) if out is not None else Path("outputs") / plan.name
    folder = DatasetFolder(out)
    folder.check(plan, overwrite)
    executor = make_executor(workers, scheduler, recycle_after)
    try:
        finished = folder.prepare(plan, overwrite)
    except BaseException:
        executor.close()
        raise
    summary = Summary(name=plan.name, out=out, frames=plan.count, skipped=len(finished), attempts=retries + 1)
    todo = [i for i in range(plan.count) if i not in finished]
    bar = _bar(plan.count, len(finished), plan.name, quiet)

    def on_result(record: dict) -> None:
        data = record.pop("data", None)
        if data is not None:
            folder.write_files(data)
        folder.append(record)
        finished[record["frame_index"]] = record
        summary.rendered += 1
        bar.update(1)

    def on_failure(index: int, error: BaseException) -> None:
        summary.failed[index] = f"{type(error).__name__}: {error}"

    try:
        run_frames(executor, plan, todo, out, on_result, on_failure, retries=retries, recycle_after=recycle_after)
    finally:
        bar.close()
    records = folder.finish(finished)
    from .exporters import write_exports

    summary.notes = write_exports(out, records)
    if plan.cameras:  # the rig's geometry is the same in every frame: its intrinsics and relative poses
        from ..io.metadata import write_json
        from ..rig import rig_json

        rig = rig_json(plan.frame(0)[1].rig)
        if not (out / "rig.json").is_file() or json.loads((out / "rig.json").read_text()) != json.loads(json.dumps(rig)):
            write_json(out / "rig.json", rig)
    summary.seconds = time.perf_counter() - t0
    return summary

