"""OpenEXR files through the OpenEXR package (3.3+ API)."""

from __future__ import annotations

import errno
import os
from pathlib import Path

import numpy as np
import OpenEXR

from .atomic import atomic_path


def write_exr(path: str | Path, channels: dict) -> None:
    """Write named single-channel images to one scanline EXR, atomically.

    Parameters
    ----------
    path : str or pathlib.Path
    channels : dict of str -> ndarray (H, W)
        float32 (or float16) and uint32 arrays; names such as ``R``, ``Z``,
        ``normal.X``, ``mask.ID``.
    """
    data = {}
    for name, arr in channels.items():
        arr = np.ascontiguousarray(arr)
        if arr.dtype not in (np.float32, np.float16, np.uint32):
            arr = arr.astype(np.float32)
        data[name] = arr
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    _use_threads()
    with atomic_path(path) as tmp:
        with OpenEXR.File(header, data) as f:
            f.write(str(tmp))
        _check_written(tmp)


def _use_threads() -> None:
    """Let OpenEXR compress (and read back) line blocks on the CPUs this process may use.

    Its thread pool is off by default; with it a 256 x 256 frame's EXR takes
    9 ms instead of 15, and the file's bytes are the same for any count.
    """
    if OpenEXR.global_thread_count() == 0:
        cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
        OpenEXR.set_global_thread_count(cpus)


def _check_written(tmp: Path) -> None:
    """Read the file back: OpenEXR does not report every failed write (a small file on a full disk)."""
    try:
        with OpenEXR.File(str(tmp)) as f:
            f.channels()
    except Exception as e:
        st = os.statvfs(tmp.parent)
        if st.f_bavail == 0:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(tmp)) from e
        raise RuntimeError(f"{tmp.name}: OpenEXR wrote a file it cannot read back ({e})") from e

