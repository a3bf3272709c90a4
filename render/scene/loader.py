"""Read and validate scene files in our TOML format."""

from __future__ import annotations

import copy
from pathlib import Path

from pydantic import ValidationError

from ..errors import KeyedError, SceneError
from .description import Scene


def _resolve(base: Path, file: str) -> str:
    p = Path(file)
    return str(p if p.is_absolute() else (base / p).resolve())


def apply_overrides(raw: dict, overrides: dict) -> dict:
    """Apply ``{object_name: {field: value}}`` to the raw scene dict.

    Raises
    ------
    KeyedError
        ``name`` when no object has that name.
    """
    raw = copy.deepcopy(raw)
    objects = raw.get("objects", [])
    for name, fields in overrides.items():
        matches = [o for i, o in enumerate(objects) if isinstance(o, dict) and o.get("name", f"object_{i + 1}") == name]
        if not matches:
            raise KeyedError(name, "no object of that name in the scene")
        if not isinstance(fields, dict):
            raise KeyedError(name, "must be a table of object fields")
        matches[0].update(fields)
    return raw


def load_scene(path, overrides=None) -> Scene:
    """Load ``path`` (our TOML format) into a validated :class:`Scene`.

    Relative file names inside (meshes, textures, environment maps) are
    resolved against the scene file's folder and must exist.

    Parameters
    ----------
    path : str or pathlib.Path
    overrides : dict, optional
        ``{object_name: {field: value}}`` from the config's ``[scene.objects]``.

    Raises
    ------
    SceneError
        One ``file: key: message`` line per problem.
    KeyedError
        An override names an object that does not exist.
    """
    from ..config import read_toml, validation_lines

    path = Path(path)
    try:
        raw = read_toml(path)
    except SceneError:
        raise
    except Exception as e:  # read_toml raises ConfigError; here it is a scene problem
        raise SceneError(getattr(e, "lines", [str(e)]))
    if overrides:
        raw = apply_overrides(raw, overrides)
    try:
        scene = Scene.model_validate(raw)
    except ValidationError as e:
        raise SceneError(validation_lines(path, e))
    scene.path = str(path)
    base = path.parent
    problems = []
    for i, obj in enumerate(scene.objects):
        if obj.file is not None:
            obj.file = _resolve(base, obj.file)
            if not Path(obj.file).exists():
                problems.append(f"{path}: objects[{i}].file: no such file '{obj.file}'")
            elif Path(obj.file).suffix.lower() not in (".obj", ".ply"):
                problems.append(f"{path}: objects[{i}].file: meshes are .obj or .ply (got '{Path(obj.file).name}')")
    for mat_key, mat in [(f"materials.{k}", m) for k, m in scene.materials.items()] + [
        (f"objects[{i}].material", o.material) for i, o in enumerate(scene.objects) if not isinstance(o.material, str)
    ]:
        tex = mat.color
        if tex is not None and getattr(tex, "type", None) == "image":
            tex.file = _resolve(base, tex.file)
            if not Path(tex.file).exists():
                problems.append(f"{path}: {mat_key}.color.file: no such file '{tex.file}'")
    for i, light in enumerate(scene.lights):
        if light.file is not None:
            light.file = _resolve(base, light.file)
            if not Path(light.file).exists():
                problems.append(f"{path}: lights[{i}].file: no such file '{light.file}'")
    if problems:
        raise SceneError(problems)
    return scene
