"""Atomic file writes: an interrupted or failed write never leaves a truncated file.

Every file the package writes goes through :func:`atomic_path` (or the
helpers on top of it): the writer fills a temporary ``.<stem>.tmp-*<suffix>``
file in the target's folder, which is synced and then renamed over the
target. While it is being written the temporary file is locked (``flock``),
so :func:`remove_stale_temporaries` can tell the leftovers of a killed
process (unlocked: Linux releases a dead process's locks) from the files
another live process is writing into the same folder.

:func:`all_or_nothing` groups writes: inside it the renames wait until the
block ends, so a failure in any write (a full disk, a read-only folder)
leaves none of the group's files, and no temporary file.

A write that fails because the disk is full or not writable raises
:class:`~render.errors.DiskError` (exit status 1, one line naming the
folder and the cause); any other failure keeps its own exception.
"""

from __future__ import annotations

import contextlib
import contextvars
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

from ..errors import disk_error

try:
    import fcntl
except ImportError:  # not a POSIX system: no locks, leftovers are removed whenever found
    fcntl = None

TMP_MARK = ".tmp-"
#: attempts at a temporary file that another process's cleanup took away between its creation and its lock
_ATTEMPTS = 5


def _file_mode() -> int:
    """0o666 less the process umask: what open() would have given (mkstemp gives 0o600)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


_MODE = _file_mode()
#: the writes of the innermost all_or_nothing block: (fd, temporary, target) waiting for their rename
_pending: contextvars.ContextVar = contextvars.ContextVar("render_atomic_pending", default=None)


# ---------------------------------------------------------------- the system calls every write goes through
# (one place each, so that tests can simulate a full or read-only disk at any write)
def _sync(fd: int, target: Path) -> None:
    """Flush a written file to the disk (where a full disk or quota shows at the latest)."""
    os.fsync(fd)


def _replace(tmp: str | Path, target: Path) -> None:
    """Put a finished temporary file in place of ``target``."""
    os.replace(tmp, target)


def try_lock(fd: int, blocking: bool = False) -> bool:
    """``flock`` ``fd`` exclusively; False when another process holds it (never, without fcntl)."""
    if fcntl is None:
        return True
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | (0 if blocking else fcntl.LOCK_NB))
    except BlockingIOError:
        return False
    return True


def _raise(error: BaseException, target) -> None:
    """Re-raise ``error``, as a DiskError when the disk is full or not writable."""
    disk = disk_error(error, target) if isinstance(error, Exception) else None
    if disk is not None and disk is not error:
        raise disk from error
    raise error


def _mkdirs(folder: Path) -> list[Path]:
    """Create ``folder`` and its missing parents; the ones created, outermost first."""
    missing = []
    p = folder
    while not p.exists() and p != p.parent:
        missing.append(p)
        p = p.parent
    folder.mkdir(parents=True, exist_ok=True)
    return missing[::-1]


def _temporary(path: Path) -> tuple[int, str]:
    """A new locked temporary file next to ``path``: (fd, name)."""
    for _ in range(_ATTEMPTS):
        fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}{TMP_MARK}", suffix=path.suffix, dir=path.parent)
        try:
            if try_lock(fd) and os.stat(tmp).st_ino == os.fstat(fd).st_ino:
                os.chmod(tmp, _MODE)
                return fd, tmp
        except FileNotFoundError:  # another process removed it before we locked it: take another
            pass
        os.close(fd)
    raise OSError(f"cannot keep a temporary file in {path.parent}: another process keeps removing them")


def _discard(fd: int, tmp: str) -> None:
    with contextlib.suppress(FileNotFoundError):
        os.unlink(tmp)
    with contextlib.suppress(OSError):
        os.close(fd)


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; sync and rename it over ``path`` on success.

    The temporary name keeps the suffix (some writers choose the format from
    it) and contains :data:`TMP_MARK`, so leftovers of a killed process are
    easy to recognise. On an exception the temporary file is removed. Inside
    :func:`all_or_nothing` the rename waits for the end of that block.

    Raises
    ------
    DiskError
        The disk is full or the folder not writable (at any step).
    """
    path = Path(path)
    batch = _pending.get()
    try:
        created = _mkdirs(path.parent)
        if batch is not None:
            batch["folders"].extend(created)
        fd, tmp = _temporary(path)
    except Exception as e:
        _raise(e, path)
    try:
        yield Path(tmp)
        _sync(fd, path)
        if batch is not None:
            batch["files"].append((fd, tmp, path))
            return
        _replace(tmp, path)
        os.close(fd)
    except BaseException as e:
        _discard(fd, tmp)
        _raise(e, path)


@contextlib.contextmanager
def all_or_nothing() -> Iterator[None]:
    """Commit the writes of the block together when it ends; on an exception, none of them.

    The files are renamed into place in the order they were written. When
    the block raises (or a rename fails), every temporary file is removed,
    the targets renamed so far are removed again and the folders the block
    created are removed when empty: the block wrote nothing. Nested blocks
    belong to the outermost one.
    """
    if _pending.get() is not None:
        yield
        return
    batch = {"files": [], "folders": []}
    token = _pending.set(batch)
    try:
        yield
    except BaseException:
        _pending.reset(token)
        _roll_back(batch, [])
        raise
    _pending.reset(token)
    done = []
    try:
        for fd, tmp, path in batch["files"]:
            _replace(tmp, path)
            done.append(path)
    except BaseException as e:
        _roll_back(batch, done)
        _raise(e, path)
    for fd, _, _ in batch["files"]:
        os.close(fd)


def _roll_back(batch: dict, committed: list) -> None:
    for path in committed:
        with contextlib.suppress(OSError):
            path.unlink()
    for fd, tmp, _ in batch["files"]:
        _discard(fd, tmp)
    for folder in reversed(batch["folders"]):
        with contextlib.suppress(OSError):  # not empty (another writer's files), or gone
            folder.rmdir()


def write_bytes(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (synced before the rename)."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            f.write(data)


def write_text(path: str | Path, text: str) -> None:
    write_bytes(path, text.encode("utf-8"))


def create_exclusive(path: str | Path, data: bytes) -> bool:
    """Create ``path`` with ``data`` atomically unless it exists; True when this call created it.

    Two processes creating the same file at once: exactly one wins, and the
    file is never replaced afterwards (its inode stays, so it can be locked).
    """
    path = Path(path)
    try:
        _mkdirs(path.parent)
        fd, tmp = _temporary(path)
    except Exception as e:
        _raise(e, path)
    try:
        with open(tmp, "wb") as f:
            f.write(data)
        _sync(fd, path)
        try:
            os.link(tmp, path)
        except FileExistsError:
            return False
        return True
    except BaseException as e:
        _raise(e, path)
    finally:
        _discard(fd, tmp)


def append_line(path: str | Path, line: str) -> None:
    """Append one line to ``path``, synced; on a failure the file is cut back to what it was.

    So a full disk leaves no torn line. (A process killed in the middle of
    the write can; readers drop a line without its newline, and the next
    append first ends it.)
    """
    path = Path(path)
    data = line.encode("utf-8")
    try:
        fd = os.open(path, os.O_RDWR | os.O_APPEND | os.O_CREAT, _MODE)
    except Exception as e:
        _raise(e, path)
    try:
        size = os.fstat(fd).st_size
        if size and os.pread(fd, 1, size - 1) != b"\n":  # a torn last line of a killed writer: end it first
            data = b"\n" + data
        try:
            view = memoryview(data)
            while view:
                view = view[os.write(fd, view):]
            _sync(fd, path)
        except BaseException as e:
            with contextlib.suppress(OSError):
                os.ftruncate(fd, size)
            _raise(e, path)
    finally:
        os.close(fd)


def remove_stale_temporaries(folder: str | Path) -> list[Path]:
    """Delete the temporary files in ``folder`` that no live process is writing; the ones deleted.

    A temporary file is this module's (its name starts with ``.`` and holds
    :data:`TMP_MARK`); one that is locked belongs to a writer that is alive
    (maybe another process on the same dataset) and is left alone.
    """
    folder = Path(folder)
    removed = []
    if not folder.is_dir():
        return removed
    for entry in folder.iterdir():
        if not (entry.name.startswith(".") and TMP_MARK in entry.name):
            continue
        try:
            fd = os.open(entry, os.O_RDWR)
        except (FileNotFoundError, IsADirectoryError):
            continue
        try:
            if try_lock(fd) and os.path.isfile(entry) and os.stat(entry).st_ino == os.fstat(fd).st_ino:
                entry.unlink()
                removed.append(entry)
        finally:
            os.close(fd)
    return removed
