"""Exceptions that the CLI turns into exit statuses.

:class:`InputError` (and its subclasses) is bad input from the user: the CLI
prints each of its lines (``file: dotted.key: message``) and exits with 2,
without a traceback and before any file is written. :class:`EngineError` is
an environment or runtime failure (exit 1).
"""


class InputError(Exception):
    """Bad user input; ``lines`` holds one message per problem."""

    def __init__(self, lines):
        if isinstance(lines, str):
            lines = [lines]
        self.lines = list(lines)
        super().__init__("\n".join(self.lines))


class ConfigError(InputError):
    """A config file (or a value derived from it) is invalid."""


class SceneError(InputError):
    """A scene description file is invalid or missing."""


class KeyedError(ValueError):
    """A problem with one dotted key, raised by the derivation helpers.

    The config loader turns it into ``file: key: message``.
    """

    def __init__(self, key, message):
        self.key = key
        self.message = message
        super().__init__(f"{key}: {message}")


class EngineError(RuntimeError):
    """The rendering engine cannot run here (exit status 1)."""


#: errno names of the write failures that stop a whole run: the disk (or the
#: quota) is full, or the folder is read-only or not ours. Every other OSError
#: of a frame is a frame failure (retried).
DISK_ERRNOS = ("ENOSPC", "EDQUOT", "EACCES", "EPERM", "EROFS")


class DiskError(EngineError):
    """Writing ``path`` failed because the disk is full or not writable (exit status 1).

    Parameters
    ----------
    path : str
        The file that could not be written (its folder is named in the message).
    code : str
        The errno name, one of :data:`DISK_ERRNOS`.
    reason : str
        The system's words for it ("No space left on device").
    """

    #: what the user can do about it, added to the message (set by the command that failed)
    hint = ""

    def __init__(self, path, code, reason):
        self.path, self.code, self.reason = str(path), code, reason
        super().__init__(path, code, reason)

    def __str__(self) -> str:
        import os

        folder = os.path.dirname(self.path) or "."
        text = f"cannot write to {folder}/: {self.reason} ({self.code}, writing {os.path.basename(self.path)})"
        return f"{text}; {self.hint}" if self.hint else text


def disk_error(error: BaseException, path) -> "DiskError | None":
    """The :class:`DiskError` that ``error`` (raised while writing ``path``) stands for, or ``None``."""
    import errno as errno_module
    import os

    if isinstance(error, DiskError):
        return error
    code = errno_module.errorcode.get(getattr(error, "errno", None) or 0)
    if isinstance(error, OSError) and code in DISK_ERRNOS:
        return DiskError(getattr(error, "filename", None) or path, code, os.strerror(error.errno))
    for code in DISK_ERRNOS:  # writers in C++ (OpenEXR) raise RuntimeError with the system's words in it
        number = getattr(errno_module, code, None)
        if number is not None and os.strerror(number) in str(error):
            return DiskError(path, code, os.strerror(number))
    return None
