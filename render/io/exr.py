"""OpenEXR files through the OpenEXR package (3.3+ API)."""

from __future__ import annotations

import errno
import os
from pathlib import Path

import numpy as np
import OpenEXR

from .atomic import atomic_path


def write_exr(path: str | Path, channels: dict, threads: int = 0) -> None:
    """Write named single-channel images to one scanline EXR, atomically.

    Parameters
    ----------
    path : str or pathlib.Path
    channels : dict of str -> ndarray (H, W)
        float32 (or float16) and uint32 arrays; names such as ``R``, ``Z``,
        ``normal.X``, ``mask.ID``.
    threads : int
        Threads OpenEXR compresses and reads back line blocks on; 0, its
        default, none but the caller's (a frame passes its render's). A
        256 x 256 frame's EXR takes 9 ms on 2 instead of 15 on 1; the file's
        bytes are the same for any count.
    """
    data = {}
    for name, arr in channels.items():
        arr = np.ascontiguousarray(arr)
        if arr.dtype not in (np.float32, np.float16, np.uint32):
            arr = arr.astype(np.float32)
        data[name] = arr
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    if OpenEXR.global_thread_count() != threads:
        OpenEXR.set_global_thread_count(threads)
    with atomic_path(path) as tmp:
        with OpenEXR.File(header, data) as f:
            f.write(str(tmp))
        _check_written(tmp)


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

