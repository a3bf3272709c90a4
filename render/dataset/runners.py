"""Run frame jobs: in this process, in local worker processes, or on a Dask cluster.

All three share one loop (:func:`run_frames`): at most a few jobs in flight
per worker, results handled as they finish (in any order: a frame's files do
not depend on who rendered it or when), a failed job retried up to
``retries`` times and then reported with its frame, never dropped.

Local workers are spawned processes (Dr.Jit's LLVM threads do not survive a
fork), each with ``cores / N`` Dr.Jit threads unless the config fixes
``render.threads``, and each replaced after ``recycle_after`` frames
(``max_tasks_per_child``) so that a long run cannot grow in memory; this
process (one worker) and Dask workers reload their scene as often instead.
On Linux local workers die with the parent (``PR_SET_PDEATHSIG``), so a
killed run leaves no orphan writing into the folder.
"""

from __future__ import annotations

import collections
import concurrent.futures as cf
import multiprocessing
import os
import signal
from collections.abc import Callable, Iterable
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..errors import InputError
from .worker import frame_job

if TYPE_CHECKING:
    from .plan import DatasetPlan

#: attempts after the first before a frame counts as failed
RETRIES = 2
#: frames a worker process renders before it is replaced
RECYCLE_AFTER_FRAMES = 100
#: jobs queued per worker, so that none waits for work
JOBS_PER_WORKER = 2


def _die_with_parent() -> None:
    """Worker initializer: ask Linux to SIGKILL this process when its parent dies."""
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        PR_SET_PDEATHSIG = 1
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    except (OSError, AttributeError):  # not Linux: workers end when their pipe closes
        pass
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle


class _Inline:
    """Jobs run in this process as they are submitted."""

    slots = 1
    wait = staticmethod(cf.wait)

    def submit(self, fn: Callable[..., Any], *args: Any) -> cf.Future:
        future = cf.Future()
        try:
            future.set_result(fn(*args))
        except Exception as e:  # reported like a worker's failure
            future.set_exception(e)
        return future

    def close(self) -> None:
        pass


class _Processes:
    """``workers`` spawned processes, replaced after ``recycle_after`` frames each."""

    wait = staticmethod(cf.wait)

    def __init__(self, workers: int, recycle_after: int):
        self.workers, self.recycle_after = workers, recycle_after
        self.slots = JOBS_PER_WORKER * workers
        self._start()

    def _start(self):
        self.pool = cf.ProcessPoolExecutor(self.workers, mp_context=multiprocessing.get_context("spawn"),
                                           initializer=_die_with_parent, max_tasks_per_child=self.recycle_after)

    def submit(self, fn: Callable[..., Any], *args: Any) -> cf.Future:
        return self.pool.submit(fn, *args)

    def restart(self) -> None:
        """After a worker died (a crash or the OOM killer): a fresh pool for the retries."""
        self.pool.shutdown(wait=False, cancel_futures=True)
        self._start()

    def close(self) -> None:
        self.pool.shutdown(wait=False, cancel_futures=True)


class _Dask:
    """An existing Dask distributed cluster; files come back as bytes."""

    def __init__(self, address: str):
        try:
            from distributed import Client, wait
        except ImportError:
            raise InputError("render: --scheduler: needs Dask (pip install 'render[dask]')")
        try:
            self.client = Client(address, timeout="10s", set_as_default=False)
        except (OSError, TimeoutError, ValueError) as e:
            raise InputError(f"render: --scheduler: cannot reach the Dask scheduler at {address!r} ({type(e).__name__}: {e})")
        self._wait = wait
        self.slots = JOBS_PER_WORKER * max(1, sum(self.client.nthreads().values()))

    def wait(self, futures: Iterable[Any], return_when: str) -> Any:
        with self.client.as_current():  # distributed.wait looks for the current client
            return self._wait(list(futures), return_when=return_when)

    def submit(self, fn: Callable[..., Any], *args: Any) -> Any:
        return self.client.submit(fn, *args, pure=False)

    def close(self) -> None:
        self.client.close()


def threads_per_worker(config_threads: int, workers: int) -> int | None:
    """Dr.Jit threads for each of ``workers`` local processes (the config's value when it sets one)."""
    if config_threads:
        return None
    return max(1, (os.cpu_count() or 1) // workers)


def make_executor(workers: int = 1, scheduler: str | None = None, recycle_after: int = RECYCLE_AFTER_FRAMES) -> _Inline | _Processes | _Dask:
    """The executor for ``--workers`` / ``--scheduler`` (connecting to Dask before anything is written)."""
    if scheduler:
        return _Dask(scheduler)
    if workers > 1:
        return _Processes(workers, recycle_after)
    return _Inline()


def run_frames(executor: _Inline | _Processes | _Dask, plan: DatasetPlan, indices: Iterable[int], out_root: Path,
               on_result: Callable[[dict], None], on_failure: Callable[[int, BaseException], None], retries: int = RETRIES,
               recycle_after: int = RECYCLE_AFTER_FRAMES) -> None:
    """Render ``indices`` of ``plan`` on ``executor``.

    Parameters
    ----------
    executor
        From :func:`make_executor`.
    plan : render.dataset.plan.DatasetPlan
    indices : iterable of int
    out_root : pathlib.Path
        The dataset folder (local workers write into it; Dask workers return bytes).
    on_result : callable
        ``on_result(record)`` for every finished frame, in the order they finish.
    on_failure : callable
        ``on_failure(index, exception)`` once a frame has failed ``retries + 1`` times.
    """
    if isinstance(executor, _Dask):  # the files come back; the workers reload their scene every recycle_after frames
        args = (None, None, recycle_after)
    elif isinstance(executor, _Processes):  # replaced after recycle_after frames (max_tasks_per_child)
        threads = threads_per_worker(plan.raw.get("render", {}).get("threads", 0), executor.workers)
        args = (str(out_root), threads, None)
    else:  # this process reloads its scene every recycle_after frames
        args = (str(out_root), None, recycle_after)
    pending = collections.deque(indices)
    attempts = collections.Counter()
    running = {}
    try:
        while pending or running:
            while pending and len(running) < executor.slots:
                index = pending.popleft()
                running[executor.submit(frame_job, plan, index, *args)] = index
            done, _ = executor.wait(running, return_when=cf.FIRST_COMPLETED)
            broken = False
            for future in done:
                index = running.pop(future)
                error = future.exception()
                if error is None:
                    on_result(future.result())
                    continue
                broken = broken or isinstance(error, BrokenProcessPool)
                attempts[index] += 1
                if attempts[index] > retries:
                    on_failure(index, error)
                else:
                    pending.append(index)
            if broken:  # every job in flight died with the pool: count them as attempts too
                for index in running.values():
                    attempts[index] += 1
                    if attempts[index] > retries:
                        on_failure(index, BrokenProcessPool("a worker process died"))
                    else:
                        pending.append(index)
                running.clear()
                executor.restart()
    finally:
        executor.close()
