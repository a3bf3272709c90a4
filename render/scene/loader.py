"""Read and validate scene files in our TOML format."""

from __future__ import annotations

import copy
import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from pydantic import ValidationError

from ..errors import ConfigError, InputError, SceneError
from ..validation import file_problem, join_key, key_part, read_toml, validation_items, validation_lines
from .description import Scene


def _resolve(base: Path, file: str) -> str:
    p = Path(file)
    return str(p if p.is_absolute() else (base / p).resolve())


def _files_absolute(fields: dict, base: Path) -> dict:
    """Copy of override ``fields`` with their file names (mesh, image texture) resolved against ``base``."""
    fields = copy.deepcopy(fields)
    if isinstance(fields.get("file"), str) and fields["file"] and "\x00" not in fields["file"]:
        fields["file"] = _resolve(base, fields["file"])
    color = fields.get("material", {}).get("color") if isinstance(fields.get("material"), dict) else None
    if isinstance(color, dict) and isinstance(color.get("file"), str) and color["file"] and "\x00" not in color["file"]:
        color["file"] = _resolve(base, color["file"])
    return fields


def apply_overrides(raw: dict, overrides: dict, base: Path | None = None) -> tuple[dict, dict[int, str], list[str]]:
    """Apply ``{object_name: {field: value}}`` to the raw scene dict.

    Parameters
    ----------
    raw : dict
        The parsed scene file.
    overrides : dict
        From the config's ``[scene.objects]``.
    base : pathlib.Path, optional
        Folder that relative file names in the overrides are relative to
        (the config file's).

    Returns
    -------
    raw : dict
        A copy with the overrides applied.
    touched : dict
        ``{object index: name}`` of the overridden objects.
    missing : list of str
        Override names that match no object.
    """
    raw = copy.deepcopy(raw)
    objects = raw.get("objects", [])
    touched, missing = {}, []
    for name, fields in overrides.items():
        index = next((i for i, o in enumerate(objects) if o.get("name", f"object_{i + 1}") == name), None)
        if index is None:
            missing.append(name)
            continue
        objects[index].update(_files_absolute(fields, base) if base is not None else fields)
        touched[index] = name
    return raw, touched, missing


def _override_key(key: str, touched: dict[int, str]) -> str:
    """``objects[3].radius`` -> ``scene.objects.<name of object 3>.radius``."""
    m = re.match(r"objects\[(\d+)\]", key)
    if m and int(m.group(1)) in touched:
        return join_key(f"scene.objects.{key_part(touched[int(m.group(1))])}", key[m.end():].lstrip("."))
    return join_key("scene.objects", key)


def load_scene(path: str | Path, overrides: dict | None = None, overrides_file: str | Path | None = None) -> Scene:
    """Load ``path`` (our TOML format, or a glTF file as the whole scene: :mod:`render.scene.gltf_scene`) into a validated :class:`Scene`.

    Relative file names inside (meshes, textures, environment maps) are
    resolved against the scene file's folder and must exist; file names in
    overrides are relative to the folder of ``overrides_file``.

    Parameters
    ----------
    path : str or pathlib.Path
    overrides : dict, optional
        ``{object_name: {field: value}}`` from the config's ``[scene.objects]``.
    overrides_file : str or pathlib.Path, optional
        The config file the overrides come from: their errors name it and the
        key ``scene.objects.<name>.<field>``. Default: the scene file.

    Raises
    ------
    SceneError
        One ``file: key: message`` line per problem of the scene file.
    ConfigError
        One ``config: scene.objects.<name>...: message`` line per problem
        that an override brings in (with the scene's own, if any).
    """
    path = Path(path)
    if path.suffix.lower() in (".glb", ".gltf"):  # a glTF file as the whole scene
        from .gltf_scene import gltf_scene_table

        raw = gltf_scene_table(path)
    else:
        try:
            raw = read_toml(path)
        except InputError as e:  # read_toml raises ConfigError; here it is a scene problem
            raise SceneError(e.lines)
    try:
        scene = Scene.model_validate(raw)
    except ValidationError as e:
        raise SceneError(validation_lines(path, e))
    touched = {}
    if overrides:
        source = Path(overrides_file) if overrides_file is not None else path
        raw, touched, missing = apply_overrides(raw, overrides, source.parent)
        if missing:
            raise ConfigError([f"{source}: scene.objects.{key_part(name)}: no object of that name in {path}" for name in missing])
        try:
            scene = Scene.model_validate(raw)
        except ValidationError as e:
            raise ConfigError([f"{source}: {_override_key(key, touched)}: {message}" for key, message in validation_items(e)])
    scene.path = str(path)

    def origin(index: int, field: str) -> tuple[Path, str]:
        """File and key prefix that an object's field came from."""
        name = touched.get(index)
        if name is not None and field in overrides[name]:
            return source, f"scene.objects.{key_part(name)}"
        return path, f"objects[{index}]"

    base = path.parent
    problems = []

    def check(file: str, where: str | Path, key: str, suffixes: Sequence[str] | None = None) -> str:
        """The resolved file name; a problem line when it is not a readable file of the right kind."""
        file = _resolve(base, file)
        problem = file_problem(Path(file))
        if problem:
            problems.append(f"{where}: {key}: {problem} '{file}'")
        elif suffixes and Path(file).suffix.lower() not in suffixes:
            problems.append(f"{where}: {key}: must be one of {', '.join(suffixes)} (got '{Path(file).name}')")
        return file

    for i, obj in enumerate(scene.objects):
        if obj.file is not None:
            where, prefix = origin(i, "file")
            suffixes = (".glb", ".gltf", ".obj", ".ply") if obj.shape == "asset" else (".obj", ".ply")
            obj.file = check(obj.file, where, f"{prefix}.file", suffixes)
    materials = [(path, f"materials.{k}", m) for k, m in scene.materials.items()]
    for i, o in enumerate(scene.objects):
        if not isinstance(o.material, str):
            where, prefix = origin(i, "material")
            materials.append((where, f"{prefix}.material", o.material))
    for where, key, mat in materials:
        tex = mat.color
        if tex is not None and getattr(tex, "type", None) == "image":
            tex.file = check(tex.file, where, f"{key}.color.file")
    for i, light in enumerate(scene.lights):
        if light.file is not None:
            light.file = check(light.file, path, f"lights[{i}].file")
    if not problems:
        _split_assets(scene, origin, problems)
    if problems:
        raise (SceneError if all(p.startswith(f"{path}: ") for p in problems) else ConfigError)(problems)
    return scene


def _split_assets(scene: Scene, origin, problems: list[str]) -> None:
    """Replace each ``split = true`` asset by one object per mesh node (:mod:`render.scene.asset_nodes`).

    Object ``<name>/<node>`` is the node alone (``node = "<node>"``), placed
    where the asset put it: ``position``, ``rotation_deg`` and ``scale``
    compose the asset's placement with the node's model frame (a uniform
    scale; a non-uniform one has no such composition and is refused, as is
    an angular velocity: each node would spin about its own origin).
    """
    from scipy.spatial.transform import Rotation

    from .asset_data import AssetError
    from .asset_import import read_asset
    from .asset_nodes import mesh_nodes, node_asset
    from .description import Object

    objects = []
    for i, obj in enumerate(scene.objects):
        if obj.shape != "asset" or not obj.split:
            objects.append(obj)
            continue
        where, prefix = origin(i, "split")
        s = obj.scale_vector()
        if not np.allclose(s, s[0], rtol=1e-12, atol=0.0):
            problems.append(f"{where}: {prefix}.scale: split = true needs a uniform scale (got {s.tolist()})")
            continue
        if any(obj.angular_velocity_dps):
            problems.append(f"{where}: {prefix}.angular_velocity_dps: split = true: each node would spin about its own origin")
            continue
        try:
            asset = read_asset(obj.file, obj.units)
            nodes = [(node, node_asset(asset, node)[0]) for node in mesh_nodes(asset)]
        except AssetError as e:  # the file's own problem: render check names it (render.scene.assets.scene_problems)
            file_where, file_prefix = origin(i, "file")
            problems.append(f"{file_where}: {file_prefix}.file: '{obj.file}': {e}")
            continue
        fields = obj.model_dump(exclude_unset=True, exclude={"split"})
        placement = obj.to_world()
        for node, frame in nodes:
            m = placement @ frame  # [R s R_n | p + s R n]: a rotation times the uniform scale
            fields.update(name=f"{obj.name}/{node}", node=node, position=m[:3, 3].tolist(),
                          rotation_deg=Rotation.from_matrix(m[:3, :3] / s[0]).as_euler("xyz", degrees=True).tolist())
            objects.append(Object.model_validate(fields))
    names = [o.name for o in objects]
    for name in sorted({n for n in names if names.count(n) > 1}):
        problems.append(f"{scene.path}: objects: {name!r} names two objects (an asset split into nodes gives '<name>/<node>')")
    if not problems:
        scene.objects = objects
