"""The cluster recipes of docs/dataset.md ("Workers"), run here on localhost.

* Two hosts: ``dask scheduler`` and ``dask worker`` started from the command
  line as separate processes (on free loopback ports), then
  ``render dataset CONFIG --scheduler tcp://127.0.0.1:PORT``: exactly the
  commands of the recipe.
* SLURM with dask-jobqueue: the recipe's ``SLURMCluster(...)`` call, read
  from the page, makes the job script SLURM would get (checked for the
  booked CPUs, one Dask thread, the lifetime); the script is then run here
  with ``bash`` instead of ``sbatch`` (jobqueue's own ``LocalJob`` trick) and
  its worker renders the dataset.

The reference is a run in this process (``render.threads = 1``): every file
must be the same bytes.
"""

from __future__ import annotations

import os
import re
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from render.dataset.run import run_dataset
from tests.dataset.small import assert_same_dataset, reference_dataset, small_config
from tests.helpers import ROOT

FRAMES = 4
BIN = Path(sys.executable).parent
DOC = (ROOT / "docs" / "dataset.md").read_text()


@pytest.fixture(scope="module")
def config(tmp_path_factory):
    return small_config(tmp_path_factory.mktemp("cluster"), frames=FRAMES)


@pytest.fixture(scope="module")
def reference(config):
    return reference_dataset(config, FRAMES)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def test_the_recipe_is_on_the_page():
    for command in ("dask scheduler", "dask worker tcp://", "--nthreads 1", "render dataset CONFIG --scheduler tcp://", "SLURMCluster("):
        assert command in DOC, command


def test_scheduler_and_worker_from_the_command_line(config, reference, tmp_path):
    from distributed import Client

    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    scheduler = subprocess.Popen([BIN / "dask", "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                                 cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    worker = None
    try:
        worker = subprocess.Popen([BIN / "dask", "worker", address, "--host", "127.0.0.1", "--nthreads", "1", "--nworkers", "2",
                                   "--lifetime", "4h", "--lifetime-stagger", "10m", "--no-dashboard", "--local-directory", str(tmp_path / "scratch")],
                                  cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        t0 = time.monotonic()
        while True:  # the scheduler takes a moment to listen
            try:
                with Client(address, timeout="5s") as client:
                    client.wait_for_workers(2, timeout=60)
                break
            except OSError:
                assert scheduler.poll() is None and time.monotonic() - t0 < 60
                time.sleep(0.2)
        out = tmp_path / "out"
        run = subprocess.run([BIN / "render", "dataset", str(config), "--out", str(out), "--scheduler", address], cwd=ROOT,
                             capture_output=True, text=True, timeout=300)
        assert run.returncode == 0, run.stderr
        assert f"render: dataset small: {FRAMES} frames ({FRAMES} rendered, 0 already done)" in run.stderr
    finally:
        if worker is not None:
            stop(worker)
        stop(scheduler)
    assert_same_dataset(out, reference, FRAMES)


def slurm_call() -> str:
    """The text of the recipe's ``SLURMCluster(...)`` call."""
    m = re.search(r"^cluster = (SLURMCluster\(.*?\n\))", DOC, re.S | re.M)
    assert m, "docs/dataset.md has no `cluster = SLURMCluster(...)` block"
    return m.group(1)


def test_slurm_recipe_with_dask_jobqueue(config, reference, tmp_path):
    from dask_jobqueue import SLURMCluster
    from dask_jobqueue.slurm import SLURMJob
    from tornado.process import Subprocess

    class RunHere(SLURMJob):
        """The SLURM job script, run with bash here instead of submitted with sbatch."""

        async def _submit_job(self, script_filename):
            self.process = Subprocess(["bash", script_filename], stdout=Subprocess.STREAM, stderr=Subprocess.STREAM, cwd=str(ROOT))
            lines = []
            while True:  # until the worker has joined the scheduler
                line = (await self.process.stderr.read_until(b"\n")).decode()
                lines.append(line)
                if "Registered to:" in line:
                    return str(self.process.pid)
                assert len(lines) < 500, "".join(lines)

        @classmethod
        async def _close_job(cls, job_id, cancel_command):
            import os
            import signal

            os.kill(int(job_id), signal.SIGTERM)

    def here(**options):
        """The recipe's cluster, its scheduler and workers on the loopback, its prologue this venv's."""
        options["job_script_prologue"] = [f"export PATH={BIN}:$PATH"]
        options["worker_extra_args"] = [*options.get("worker_extra_args", []), "--host", "127.0.0.1",
                                        "--local-directory", str(tmp_path / "scratch")]
        return SLURMCluster(job_cls=RunHere, scheduler_options={"host": "127.0.0.1", "dashboard_address": None},
                            python=sys.executable, **options)

    cluster = eval(slurm_call(), {"SLURMCluster": here})
    try:
        script = cluster.job_script()
        print(script)
        assert re.search(r"^#SBATCH --cpus-per-task=8$", script, re.M)  # what each job books
        worker_line = script.strip().splitlines()[-1]
        assert "distributed.cli.dask_worker" in worker_line and "--nthreads 1 " in worker_line  # one Dask thread per process
        assert "--lifetime 230m" in worker_line
        cluster.scale(jobs=1)
        from distributed import Client

        with Client(cluster) as client:
            client.wait_for_workers(1, timeout=120)
        out = tmp_path / "out"
        summary = run_dataset(config, out, scheduler=cluster.scheduler_address, quiet=True)
        assert summary.rendered == FRAMES and not summary.failed
    finally:
        cluster.close()
    assert_same_dataset(out, reference, FRAMES)
    # nothing is left in the workers' scratch once they are gone: SIGTERM reaches the job's shell
    # first, and a worker interrupted in a frame removes its directory while it exits, so give
    # the processes time to finish exiting instead of looking the moment close() returns
    deadline = time.monotonic() + 30.0
    while _frame_dirs(tmp_path / "scratch") and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not _frame_dirs(tmp_path / "scratch")


def _frame_dirs(scratch: Path) -> list[str]:
    """Our per-frame folders under ``scratch``. os.walk skips what vanishes under it: the exiting
    Dask workers remove their own folders meanwhile (Path.rglob raised FileNotFoundError then)."""
    return [name for _, dirs, _ in os.walk(scratch) for name in dirs if name.startswith("render-frame-")]


def test_dask_jobqueue_is_in_the_dask_extra():
    import tomllib

    extra = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]["dask"]
    assert any(req.startswith("dask-jobqueue") for req in extra), extra
    assert shutil.which("dask", path=str(BIN))
