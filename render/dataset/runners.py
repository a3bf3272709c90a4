"""Run frame jobs: in this process, in local worker processes, or on a Dask cluster.

All three share one loop (:func:`run_frames`): at most a few jobs in flight
per worker, results handled as they finish (in any order: a frame's files do
not depend on who rendered it or when), a failed job retried up to
``retries`` times and then reported with its frame, never dropped. Frames
come from a :class:`Work` source: with other processes on the same folder it
hands out only frames this process could claim, and the loop polls it every
:data:`POLL_S` seconds while the others still hold frames (a process that
dies lets go of its claims, and its frames are taken here).

Failures that are not the frame's: a full or read-only disk
(:class:`~render.errors.DiskError`) stops the run at once (the jobs in
flight are finished first, nothing is retried); a Dask task whose worker
died (SIGKILL, the OOM killer) is rescheduled by Dask's scheduler on other
workers; one that kept killing its workers fails with ``KilledWorker``
(after the scheduler's ``distributed.scheduler.allowed-failures`` deaths,
3 by default), which counts as one failed attempt here: a frame that kills
every worker it runs on is reported after ``(retries + 1) x
(allowed-failures + 1)`` worker deaths, and the other frames go on.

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
import signal
import time
from collections.abc import Callable, Iterable
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..errors import DiskError, InputError
from .worker import frame_job

if TYPE_CHECKING:
    from .plan import DatasetPlan

#: attempts after the first before a frame counts as failed
RETRIES = 2
#: frames a worker process renders before it is replaced
RECYCLE_AFTER_FRAMES = 100
#: jobs queued per worker, so that none waits for work
JOBS_PER_WORKER = 2
#: seconds between looks for frames that other processes let go of
POLL_S = 0.5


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

    def stop(self, futures: Iterable[Any]) -> bool:
        return False  # nothing is ever in flight: jobs run as they are submitted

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

    def stop(self, futures: Iterable[Any]) -> bool:
        """Wait for the jobs in flight (they write into the folder: never leave them half done); False: not dropped."""
        cf.wait(list(futures))
        return False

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

    def wait(self, futures: Iterable[Any], timeout: float | None = None, return_when: str = cf.FIRST_COMPLETED) -> Any:
        futures = list(futures)
        with self.client.as_current():  # distributed.wait looks for the current client
            try:
                return self._wait(futures, timeout=timeout, return_when=return_when)
            except TimeoutError:
                return set(), set(futures)

    def stop(self, futures: Iterable[Any]) -> bool:
        """The client writes the files: jobs in flight on the cluster are simply dropped (True)."""
        self.client.cancel(list(futures))
        return True

    def submit(self, fn: Callable[..., Any], *args: Any) -> Any:
        return self.client.submit(fn, *args, pure=False)

    def close(self) -> None:
        self.client.close()


def threads_per_worker(config_threads: int, workers: int) -> int | None:
    """Dr.Jit threads for each of ``workers`` local processes: a share of the CPUs this process may use.

    ``None`` when the config sets ``render.threads`` (then that value, at
    most the CPUs a worker may use).
    """
    if config_threads:
        return None
    from ..engine.setup import available_cpus

    return max(1, available_cpus() // workers)


class Work:
    """The frames to render, in order, with nothing shared: every frame is this process's.

    :func:`run_frames` asks :meth:`take` for the next frame, reports with
    :meth:`done` (its manifest line is written) or :meth:`give_up`, and
    polls while :meth:`waiting`. :class:`render.dataset.run.SharedWork` hands
    out only frames that no other process renders.
    """

    def __init__(self, indices: Iterable[int]):
        self.todo = collections.deque(indices)

    def take(self) -> int | None:
        """The next frame to render now, or ``None``."""
        return self.todo.popleft() if self.todo else None

    def waiting(self) -> bool:
        """Whether frames remain that other processes hold (ask :meth:`take` again later)."""
        return False

    def done(self, index: int) -> None:
        pass

    def give_up(self, index: int) -> None:
        pass



def make_executor(workers: int = 1, scheduler: str | None = None, recycle_after: int = RECYCLE_AFTER_FRAMES) -> _Inline | _Processes | _Dask:
    """The executor for ``--workers`` / ``--scheduler`` (connecting to Dask before anything is written)."""
    if scheduler:
        return _Dask(scheduler)
    if workers > 1:
        return _Processes(workers, recycle_after)
    return _Inline()


def run_frames(executor: _Inline | _Processes | _Dask, plan: DatasetPlan, work: Work | Iterable[int], out_root: Path,
               on_result: Callable[[dict], None], on_failure: Callable[[int, BaseException], None], retries: int = RETRIES,
               recycle_after: int = RECYCLE_AFTER_FRAMES, poll_s: float = POLL_S) -> None:
    """Render the frames of ``work`` on ``executor``.

    Parameters
    ----------
    executor
        From :func:`make_executor`.
    plan : render.dataset.plan.DatasetPlan
    work : Work or iterable of int
        Where the frames come from (a plain list: all of them, in order).
    out_root : pathlib.Path
        The dataset folder (local workers write into it; Dask workers return bytes).
    on_result : callable
        ``on_result(record)`` for every finished frame, in the order they finish.
    on_failure : callable
        ``on_failure(index, exception)`` once a frame has failed ``retries + 1`` times.
    poll_s : float
        Seconds between looks at frames that other processes hold.

    Raises
    ------
    DiskError
        A write failed on a full or read-only disk: after the jobs in
        flight ended, without retrying anything.
    """
    if not isinstance(work, Work):
        work = Work(work)
    if isinstance(executor, _Dask):  # the files come back; the workers reload their scene every recycle_after frames
        args = (None, None, recycle_after)
    elif isinstance(executor, _Processes):  # replaced after recycle_after frames (max_tasks_per_child)
        threads = threads_per_worker(plan.raw.get("render", {}).get("threads", 0), executor.workers)
        args = (str(out_root), threads, None)
    else:  # this process reloads its scene every recycle_after frames
        args = (str(out_root), None, recycle_after)
    retry = collections.deque()  # frames this process still holds, to try again
    attempts = collections.Counter()
    running = {}
    fatal = None

    def failed(index: int, error: BaseException) -> None:
        if isinstance(error, DiskError) or fatal is not None:
            work.give_up(index)
            return
        attempts[index] += 1
        if attempts[index] > retries:
            work.give_up(index)
            on_failure(index, error)
        else:
            retry.append(index)

    try:
        while True:
            while fatal is None and len(running) < executor.slots:
                index = retry.popleft() if retry else work.take()
                if index is None:
                    break
                running[executor.submit(frame_job, plan, index, *args)] = index
            if not running:
                if fatal is None and work.waiting():
                    time.sleep(poll_s)
                    continue
                break
            timeout = poll_s if fatal is None and work.waiting() and len(running) < executor.slots else None
            done, _ = executor.wait(running, timeout=timeout, return_when=cf.FIRST_COMPLETED)
            broken = False
            for future in done:
                index = running.pop(future)
                error = future.exception()
                if error is None:
                    try:
                        on_result(future.result())
                    except DiskError as e:
                        fatal = fatal or e
                        work.give_up(index)
                        continue
                    work.done(index)
                    continue
                if isinstance(error, DiskError):
                    fatal = fatal or error
                broken = broken or isinstance(error, BrokenProcessPool)
                failed(index, error)
            if broken:  # every job in flight died with the pool: count them as attempts too
                for index in running.values():
                    failed(index, BrokenProcessPool("a worker process died"))
                running.clear()
                executor.restart()
            if fatal is not None and running and executor.stop(running):  # local jobs end first (all or nothing)
                for index in running.values():
                    work.give_up(index)
                running.clear()
        if fatal is not None:
            raise fatal
    finally:
        for index in running.values():
            work.give_up(index)
        for index in retry:
            work.give_up(index)
        executor.close()
