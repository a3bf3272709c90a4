"""The vocabulary every config and scene schema is written in (the bottom layer).

Reading TOML, the strict pydantic base, the field types (``Vec3``,
``FileName``, ...), unions chosen by the value's TOML type, the
``file: dotted.key: message`` error lines and dotted-key helpers. Each stage
keeps its own keys next to its code (``render/camera/config.py``,
``render/sensor/config.py``, ...); :mod:`render.config` assembles a frame.
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any, Optional, Union

import tomllib
from pydantic import AfterValidator, BaseModel, ConfigDict, Discriminator, Field, Tag, ValidationError

from .errors import ConfigError, KeyedError

#: the largest image side and pixel count a config may ask for (the one pixel limit)
MAX_SIDE_PX = 16384
MAX_PIXELS = 64_000_000

PositiveFloat = Annotated[float, Field(gt=0)]
NonNegFloat = Annotated[float, Field(ge=0)]
Vec3 = Annotated[list[float], Field(min_length=3, max_length=3)]
Mat3 = Annotated[list[Vec3], Field(min_length=3, max_length=3)]


def _file_name(v: str) -> str:
    if not v:
        raise ValueError("must not be empty")
    if "\x00" in v:
        raise ValueError("must not contain a NUL character")
    return v


def _distinct(values: list) -> list:
    if len(set(values)) != len(values):
        raise ValueError(f"must not repeat a value (got {values})")
    return values


#: a list validator: no value twice (``Annotated[list[float], Distinct]``)
Distinct = AfterValidator(_distinct)

#: a file name from a config or scene file (resolved against that file's folder)
FileName = Annotated[str, AfterValidator(_file_name)]


def toml_type(value: Any) -> Optional[str]:
    """The TOML type of a parsed value: "boolean", "number", "string", "array", "table"."""
    for types, name in ((bool, "boolean"), ((int, float), "number"), (str, "string"), (list, "array"), (dict, "table")):
        if isinstance(value, types):
            return name
    return None


def typed_union(members: dict, expected: str, pick: Callable[[Any], Optional[str]] = toml_type) -> Any:
    """A union whose branch is chosen from the value before validating it.

    Pydantic reports an error from every branch of a plain union; choosing
    the branch first (by default by the value's TOML type) leaves only the
    errors of the branch the user meant. The branch tags appear in error
    locations as ``<tag>`` and :func:`_dotted` drops them.

    Parameters
    ----------
    members : dict
        ``{tag: type}``, e.g. ``{"number": PositiveFloat, "string": Literal["auto"]}``.
    expected : str
        What the value must be, for a value no branch takes ("a number > 0 or 'auto'").
    pick : callable, optional
        ``value -> tag`` (or ``None``); the TOML type by default.
    """

    def choose(value: Any) -> Optional[str]:
        for tag, tp in members.items():  # model instances (defaults, serialisation)
            if isinstance(tp, type) and issubclass(tp, BaseModel) and isinstance(value, tp):
                return f"<{tag}>"
        tag = pick(value)
        return f"<{tag}>" if tag in members else None

    branches = tuple(Annotated[tp, Tag(f"<{tag}>")] for tag, tp in members.items())
    return Annotated[Union[branches], Discriminator(choose, custom_error_type="wrong_type", custom_error_message=f"must be {expected}")]


class Strict(BaseModel):
    """Base of every schema: unknown keys are errors, no type coercion, no NaN or infinity."""

    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False)


# ------------------------------------------------------------ error lines
def key_part(name: str) -> str:
    """One part of a dotted key as TOML writes it: bare, or quoted when it has other characters."""
    return name if re.fullmatch(r"[A-Za-z0-9_-]+", name) else json.dumps(name)


def _dotted(loc) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        elif str(part).startswith(("function-", "literal[", "union[")) or (str(part).startswith("<") and str(part).endswith(">")):
            continue  # pydantic's labels of validator and union branches, not keys
        else:
            out += ("." if out else "") + key_part(str(part))
    return out


def join_key(prefix: str, key: str) -> str:
    """``join_key("objects[0]", "radius") == "objects[0].radius"``; indices attach without a dot."""
    if not prefix or not key:
        return prefix or key
    return prefix + key if key.startswith("[") else f"{prefix}.{key}"


def _short(value, limit=60) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _message(err) -> str:
    kind, ctx, got = err["type"], err.get("ctx", {}), err.get("input")
    if isinstance(ctx.get("error"), KeyedError):  # a model validator's message says what it means
        return ctx["error"].message
    if kind == "greater_than":
        return f"must be > {ctx['gt']} (got {_short(got)})"
    if kind == "greater_than_equal":
        return f"must be >= {ctx['ge']} (got {_short(got)})"
    if kind == "less_than":
        return f"must be < {ctx['lt']} (got {_short(got)})"
    if kind == "less_than_equal":
        return f"must be <= {ctx['le']} (got {_short(got)})"
    if kind == "extra_forbidden":
        return "unknown key"
    if kind == "literal_error" and ctx.get("expected", "").count(",") >= 8:  # a long list of names
        names = ctx["expected"].replace(" or ", ", ").split(", ")
        return f"unknown name (got {_short(got)}); one of {len(names)}: {', '.join(names[:8])}, ..."
    if kind == "missing":
        return "required key is missing"
    if kind == "finite_number":
        return f"must be a finite number (got {_short(got)})"
    if kind in ("too_short", "too_long"):
        return f"{err['msg'].split(' after validation')[0].lower()} (got {_short(got)})"
    msg = err["msg"].removeprefix("Value error, ")
    return f"{msg[0].lower()}{msg[1:]} (got {_short(got)})" if "got" not in msg else msg


def validation_items(exc: ValidationError) -> list[tuple[str, str]]:
    """``(dotted key, message)`` per pydantic error, one per key.

    A model validator that raises :class:`~render.errors.KeyedError` names a
    key below the model's own location.
    """
    items, seen = [], set()
    for err in exc.errors():
        key = _dotted(err["loc"])
        sub = err.get("ctx", {}).get("error")
        if isinstance(sub, KeyedError):
            key = join_key(key, sub.key)
        if key in seen:
            continue
        seen.add(key)
        items.append((key, _message(err)))
    return items


def validation_lines(path: str | Path, exc: ValidationError, prefix: str = "") -> list[str]:
    """One ``file: key: message`` line per pydantic error."""
    return [f"{path}: {join_key(prefix, key)}: {message}" for key, message in validation_items(exc)]


def file_problem(path: Path) -> Optional[str]:
    """Why ``path`` cannot be read as a file (``None`` when it can be)."""
    try:
        if path.is_file():
            return None
        return "is not a file" if path.exists() else "no such file"
    except (OSError, ValueError) as e:  # name too long, NUL byte, ...
        return f"cannot be used as a file name ({getattr(e, 'strerror', None) or e})"


def set_dotted(data: dict, key: str, value: Any) -> None:
    """Set ``data['a']['b']['c'] = value`` for ``key = 'a.b.c'``, creating tables."""
    parts = key.split(".")
    node = data
    for part in parts[:-1]:
        nxt = node.get(part)
        if nxt is None:
            nxt = node[part] = {}
        if not isinstance(nxt, dict):
            raise KeyedError(key, f"'{part}' is not a table")
        node = nxt
    node[parts[-1]] = value


def read_toml(path: Path) -> dict:
    """Parse a TOML file; unreadable, non-UTF-8 or malformed files are an InputError."""
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such file")
    except (OSError, ValueError) as e:
        raise ConfigError(f"{path}: cannot read ({getattr(e, 'strerror', None) or e})")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise ConfigError(f"{path}: not UTF-8 text (byte {e.start})")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{path}: invalid TOML: {e}")
    except RecursionError:
        raise ConfigError(f"{path}: invalid TOML: nested too deeply")


