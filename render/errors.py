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
