"""The thread count follows the CPUs the process may use (taskset, cgroup cpusets, SLURM), and the JSON says so.

Reference: the kernel's affinity mask as ``taskset`` (util-linux) sets it
and ``os.sched_getaffinity`` reads it, and Dr.Jit's own ``thread_count()``
in the rendering process. ``render.threads = 0`` must mean the CPUs of the
mask, not the machine's (Dr.Jit's default, ``hardware_concurrency``): a
pool larger than the mask is the Embree crash of mitsuba3 #716.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

from render.dataset.runners import threads_per_worker
from render.engine.setup import available_cpus, thread_count
from tests.helpers import ROOT

TASKSET = shutil.which("taskset")


def test_taskset_one_cpu_renders_with_one_thread(tmp_path):
    """`taskset -c 0 render image configs/cornell_box.toml` (issue 13), with one sample to keep it short."""
    assert TASKSET, "taskset (util-linux) is part of Debian's essential packages"
    render = [sys.executable, "-m", "render.cli"]
    out = tmp_path / "one"
    run = subprocess.run([TASKSET, "-c", "0", *render, "image", "configs/cornell_box.toml", "--spp", "1", "--out", str(out), "--quiet"],
                         cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    meta = json.loads((out / "cornell_box.json").read_text())
    assert meta["render"]["threads"] == 0  # the config's value: "the CPUs this process may use"
    assert meta["render"]["threads_used"] == 1


PROBE = """
import os, sys, json
os.sched_setaffinity(0, {0})
import drjit as dr
from render.engine.setup import start, thread_count
from render.dataset.runners import threads_per_worker
out = {}
for asked in (0, 1, 8):
    start("llvm_ad_rgb", asked)
    out[asked] = dr.thread_count()
out["workers"] = threads_per_worker(0, 2)
print(json.dumps(out))
"""


def test_a_restricted_process_never_starts_more_threads_than_its_cpus():
    """With one CPU allowed: 0 -> 1 thread, 1 -> 1, 8 -> 1 (capped), and two local workers get one each."""
    run = subprocess.run([sys.executable, "-c", PROBE], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    got = json.loads(run.stdout.strip().splitlines()[-1])
    assert got == {"0": 1, "1": 1, "8": 1, "workers": 1}


def test_this_process_counts_its_own_mask():
    cpus = len(os.sched_getaffinity(0))
    assert available_cpus() == cpus
    assert thread_count(0) == cpus and thread_count(1) == 1 and thread_count(10 * cpus) == cpus
    assert threads_per_worker(0, cpus) == 1 and threads_per_worker(3, 2) is None  # the config's own value wins
