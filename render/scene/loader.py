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
    material = fields.get("material") if isinstance(fields.get("material"), dict) else {}
    for tex in material.values():  # image textures, normal and bump maps
        if isinstance(tex, dict) and isinstance(tex.get("file"), str) and tex["file"] and "\x00" not in tex["file"]:
            tex["file"] = _resolve(base, tex["file"])
    return fields


def _merge(into: dict, over: dict) -> dict:
    """``over`` set on a copy of ``into``; a table without ``type`` changes the table it lands on field by field.

    A table with a ``type`` (a whole material, a texture) replaces what was there.
    """
    out = copy.deepcopy(into)
    for key, value in over.items():
        if isinstance(value, dict) and "type" not in value and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = value
    return out


def apply_overrides(raw: dict, overrides: dict, base: Path | None = None) -> tuple[dict, dict[int, str], list[str]]:
    """Apply ``{object_name: {field: value}}`` to the raw scene dict.

    A ``material`` table without ``type`` changes the object's own material
    (a named one is copied first) field by field, as does any table without
    ``type`` (``material.color = { file = ... }`` swaps an image texture's
    file); a table with ``type`` replaces the whole value.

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
        fields = _files_absolute(fields, base) if base is not None else fields
        material = fields.get("material")
        current = objects[index].get("material")
        if isinstance(material, dict) and "type" not in material and isinstance(current, str) and isinstance(raw.get("materials", {}).get(current), dict):
            objects[index]["material"] = copy.deepcopy(raw["materials"][current])  # a named material, changed for this object only
        objects[index] = _merge(objects[index], fields)
        touched[index] = name
    return raw, touched, missing


#: light types that make the environment (``[scene.environment]``)
ENVIRONMENT_TYPES = ("envmap", "sunsky")


#: light types that ``on`` (and ``scene.lights_on``) switches
SWITCHED_TYPES = ("point", "spot", "directional", "constant")


def apply_light_overrides(raw: dict, lights: dict, environment: dict, base: Path | None = None,
                          lights_on: list[str] | None = None) -> tuple[dict, dict[int, str], list[str]]:
    """Apply ``{light_name: {field: value}}``, the environment's fields and ``lights_on`` to the raw scene dict.

    Returns
    -------
    raw : dict
        A copy with the overrides applied (files resolved against ``base``).
    touched : dict
        ``{light index: {field: key prefix}}`` (``scene.lights.<name>`` or ``scene.environment``).
    problems : list of str
        ``(key, message)`` pairs: names that match no light, an environment the scene lacks.
    """
    raw = copy.deepcopy(raw)
    entries = raw.get("lights", [])
    touched, problems = {}, []

    def apply(index, fields, prefix):
        fields = copy.deepcopy(fields)
        if base is not None and isinstance(fields.get("file"), str) and fields["file"] and "\x00" not in fields["file"]:
            fields["file"] = _resolve(base, fields["file"])
        entries[index] = _merge(entries[index], fields)
        touched.setdefault(index, {}).update({field: prefix for field in fields})

    for name, fields in lights.items():
        index = next((i for i, light in enumerate(entries) if isinstance(light, dict) and light.get("name", f"light_{i + 1}") == name), None)
        if index is None:
            problems.append((f"scene.lights.{key_part(name)}", "no light of that name"))
            continue
        apply(index, fields, f"scene.lights.{key_part(name)}")
    if environment:
        found = [i for i, light in enumerate(entries) if isinstance(light, dict) and light.get("type") in ENVIRONMENT_TYPES]
        if len(found) != 1:
            problems.append(("scene.environment", f"the scene has {len(found)} envmap or sunsky lights, not one"))
        else:
            apply(found[0], environment, "scene.environment")
    if lights_on is not None:
        names = {light.get("name", f"light_{i + 1}"): light for i, light in enumerate(entries) if isinstance(light, dict)}
        for name in lights_on:
            if name not in names:
                problems.append(("scene.lights_on", f"no light named {name!r}"))
            elif names[name].get("type") not in SWITCHED_TYPES:
                problems.append(("scene.lights_on", f"{name!r} is a {names[name].get('type')} light: only point, spot, directional and constant lights switch"))
        for i, light in enumerate(entries):
            if isinstance(light, dict) and light.get("type") in SWITCHED_TYPES:
                apply(i, {"on": light.get("name", f"light_{i + 1}") in lights_on}, "scene.lights_on")
    return raw, touched, problems


def _override_key(key: str, touched: dict[int, str], lights: dict[int, dict] | None = None) -> str:
    """``objects[3].radius`` -> ``scene.objects.<name of object 3>.radius`` (``lights[1].file`` -> ``scene.lights.<name>.file``)."""
    m = re.match(r"lights\[(\d+)\]", key)
    if m and lights and int(m.group(1)) in lights:
        fields, rest = lights[int(m.group(1))], key[m.end():].lstrip(".")
        prefix = fields.get(rest.split(".", 1)[0], next(iter(fields.values())))
        return join_key(prefix, rest)
    m = re.match(r"objects\[(\d+)\]", key)
    if m and int(m.group(1)) in touched:
        return join_key(f"scene.objects.{key_part(touched[int(m.group(1))])}", key[m.end():].lstrip("."))
    return join_key("scene.objects", key)


def load_scene(path: str | Path, overrides: dict | None = None, overrides_file: str | Path | None = None,
               lights: dict | None = None, environment: dict | None = None, lights_on: list[str] | None = None) -> Scene:
    """Load ``path`` (our TOML format, or a glTF file as the whole scene: :mod:`render.scene.gltf_scene`) into a validated :class:`Scene`.

    Relative file names inside (meshes, textures, environment maps) are
    resolved against the scene file's folder and must exist; file names in
    overrides are relative to the folder of ``overrides_file``. A
    ``[placement]`` table is kept as written (:attr:`Scene.placement`): its
    relative ``assets`` resolve against the scene file's folder when it is
    checked against the loaded scene (:mod:`render.dataset.placed`).

    Parameters
    ----------
    path : str or pathlib.Path
    overrides : dict, optional
        ``{object_name: {field: value}}`` from the config's ``[scene.objects]``.
    overrides_file : str or pathlib.Path, optional
        The config file the overrides come from: their errors name it and the
        key ``scene.objects.<name>.<field>``. Default: the scene file.
    lights, environment : dict, optional
        ``{light_name: {field: value}}`` from ``[scene.lights]`` and the
        fields of ``[scene.environment]`` (the one envmap or sunsky light).
    lights_on : list of str, optional
        ``scene.lights_on``: the switched lights that shine (the others are off).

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
    touched, touched_lights = {}, {}
    source = Path(overrides_file) if overrides_file is not None else path
    if overrides or lights or environment or lights_on is not None:
        raw, touched, missing = apply_overrides(raw, overrides or {}, source.parent)
        if missing:
            raise ConfigError([f"{source}: scene.objects.{key_part(name)}: no object of that name in {path}" for name in missing])
        raw, touched_lights, unmatched = apply_light_overrides(raw, lights or {}, environment or {}, source.parent, lights_on)
        if unmatched:
            raise ConfigError([f"{source}: {key}: {message} in {path}" for key, message in unmatched])
        try:
            scene = Scene.model_validate(raw)
        except ValidationError as e:
            raise ConfigError([f"{source}: {_override_key(key, touched, touched_lights)}: {message}" for key, message in validation_items(e)])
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
        for field, tex in mat.image_files():
            tex.file = check(tex.file, where, f"{key}.{field}.file")
    for i, light in enumerate(scene.lights):
        if light.file is not None:
            given = touched_lights.get(i, {}).get("file")
            light.file = check(light.file, *((source, f"{given}.file") if given else (path, f"lights[{i}].file")))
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
