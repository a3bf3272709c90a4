"""Lost Dask workers and frames that always fail, on a LocalCluster of two worker processes.

A worker plugin (sent to every worker, and to the ones the nannies start
again after a death) wraps the frame writer of the worker process:

* ``KillOnce``: the first time frame 2 has rendered and its files are
  written (to the worker's scratch folder, not yet sent), the worker
  process SIGKILLs itself: mid-frame, as the OOM killer would. Dask's
  scheduler must give the frame to the other worker.
* ``AlwaysFails``: frame 3 raises every time: reported with its index and
  error after ``retries + 1`` attempts, while the others complete.

The reference is a run in this process (``render.threads = 1``, bitwise
repeatable); the Dask datasets must be the same bytes, with no temporary
file in the dataset or in the workers' scratch folders.
"""

from __future__ import annotations

import logging
import os
import signal
import time

import distributed
import pytest

from render.dataset import runners
from render.dataset.run import run_dataset
from tests.dataset.small import assert_same_dataset, reference_dataset, small_config

FRAMES = 6
KILLED, FAILING = 2, 3


class KillOnce(distributed.WorkerPlugin):
    """SIGKILL the worker process once, after frame ``index`` wrote its files, before it returns them."""

    def __init__(self, marker: str, index: int):
        self.marker, self.index = marker, index

    def setup(self, worker):
        import render.dataset.worker as w
        from render.dataset.plan import stem

        real, marker, target = w.write_frame, self.marker, stem(self.index)

        def write_then_die(frame, folder, name=None):
            files = real(frame, folder, name)
            if name == target:
                try:
                    os.close(os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY))  # only the first time, on any worker
                except FileExistsError:
                    return files
                os.kill(os.getpid(), signal.SIGKILL)
            return files

        w.write_frame = write_then_die


class AlwaysFails(distributed.WorkerPlugin):
    """Frame ``index`` raises on every attempt, unless the file ``cured`` exists."""

    def __init__(self, index: int, cured: str):
        self.index, self.cured = index, cured

    def setup(self, worker):
        import render.dataset.worker as w
        from render.dataset.plan import stem

        real, target, cured = w.write_frame, stem(self.index), self.cured

        def write_or_fail(frame, folder, name=None):
            if name == target and not os.path.exists(cured):
                raise RuntimeError(f"frame {target} is cursed")
            return real(frame, folder, name)

        w.write_frame = write_or_fail


@pytest.fixture(scope="module")
def config(tmp_path_factory):
    return small_config(tmp_path_factory.mktemp("faults"), frames=FRAMES, spp=4)


@pytest.fixture(scope="module")
def reference(config):
    return reference_dataset(config, FRAMES)


@pytest.fixture
def cluster(tmp_path):
    """Two worker processes of one thread each, their scratch folders under tmp_path/scratch."""
    from distributed import Client, LocalCluster

    scratch = tmp_path / "scratch"
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None, host="127.0.0.1",
                      local_directory=str(scratch), silence_logs=logging.ERROR) as cluster:
        with Client(cluster.scheduler_address) as client:
            client.wait_for_workers(2, timeout=60)
            yield cluster, client, scratch


def leftovers(scratch):
    return [p for p in scratch.rglob("render-frame-*")] if scratch.exists() else []


def test_a_worker_killed_mid_frame_loses_nothing(config, reference, cluster, tmp_path):
    cluster, client, scratch = cluster
    marker = tmp_path / "killed"
    client.register_plugin(KillOnce(str(marker), KILLED), name="kill-once")
    before = set(client.scheduler_info()["workers"])
    out = tmp_path / "out"
    t0 = time.perf_counter()
    summary = run_dataset(config, out, scheduler=cluster.scheduler_address, quiet=True)
    print(f"dataset of {FRAMES} frames with a worker killed in frame {KILLED}: {time.perf_counter() - t0:.1f} s")
    assert marker.exists(), "no worker was killed"
    assert summary.rendered == FRAMES and not summary.failed
    assert_same_dataset(out, reference, FRAMES)
    # the killed worker was replaced by its nanny: a worker address the cluster did not have before
    client.wait_for_workers(2, timeout=60)
    assert set(client.scheduler_info()["workers"]) != before
    cluster.close()
    assert not leftovers(scratch)


def test_a_frame_that_always_fails_is_reported_and_the_rest_completes(config, reference, cluster, tmp_path):
    cluster, client, scratch = cluster
    cured = tmp_path / "cured"
    client.register_plugin(AlwaysFails(FAILING, str(cured)), name="always-fails")
    out = tmp_path / "out"
    summary = run_dataset(config, out, scheduler=cluster.scheduler_address, quiet=True)
    assert summary.rendered == FRAMES - 1
    assert summary.failure_lines() == [f"render: frame 00000{FAILING} (dataset frame {FAILING}) failed {runners.RETRIES + 1} times: "
                                       f"RuntimeError: frame 00000{FAILING} is cursed"]
    cured.touch()  # the cause is fixed: the same command renders the missing frame
    summary = run_dataset(config, out, scheduler=cluster.scheduler_address, quiet=True)
    assert summary.rendered == 1 and summary.skipped == FRAMES - 1 and not summary.failed
    assert_same_dataset(out, reference, FRAMES)
    cluster.close()
    assert not leftovers(scratch)
