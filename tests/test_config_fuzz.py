"""Fuzz the config loader: whatever the file holds, no traceback.

``load_config`` must either return a usable camera or raise an
:class:`~render.errors.InputError` whose lines all read ``<file>: ...`` (the
config or its scene file). Any other exception fails the test. Three kinds of
input: random TOML documents (random keys mixed with the real key names,
values of every TOML type), valid configs with random keys set to random
values or removed, and random bytes (alone or spliced into a valid config).
A fourth test fuzzes the scene file a valid config names (mutated scenes).
Hypothesis runs derandomized (a fixed seed) so CI sees the same examples
every time.
"""

from __future__ import annotations

import datetime as dt
import json
import math
import tempfile
import typing
import warnings
from pathlib import Path

import numpy as np
import pytest
import tomllib
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pydantic import BaseModel

from render.api import load_config
from render.config import Config
from render.errors import InputError
from render.scene.description import Scene

FUZZ = settings(max_examples=120, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

SCENE = """
[[objects]]
name = "ball"
shape = "sphere"
radius = 0.5

[[objects]]
name = "tri"
shape = "mesh"
file = "triangle.obj"

[[lights]]
type = "constant"
radiance = [1.0, 1.0, 1.0]
"""

#: valid starting points, one per intrinsics group and pose form
BASES = [
    {"scene": {"file": "scene.toml"},
     "camera": {"width": 64, "height": 48, "fx": 60.0, "fy": 55.0, "cx": 30.0, "cy": 20.0, "skew": 0.5,
                "position": [0.0, 0.0, 3.0], "look_at": [0.0, 0.0, 0.0], "distortion": {"k1": -0.1, "p1": 0.001}}},
    {"name": "tl", "seed": 3, "scene": {"file": "scene.toml", "objects": {"ball": {"radius": 0.3}}},
     "camera": {"model": "thin_lens", "width": 64, "height": 48, "sensor_width_mm": 36.0,
                "position": [0.0, 1.0, 3.0], "look_at": [0.0, 0.5, 0.0], "up": [0.0, 1.0, 0.0],
                "lens": {"focal_length_mm": 50.0, "f_number": 2.8, "focus_distance_m": 2.5}},
     "render": {"spp": 4, "max_depth": 3}},
    {"scene": {"file": "scene.toml"},
     "camera": {"model": "orthographic", "width": 32, "height": 32, "metres_per_pixel": 0.01,
                "R": [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], "t": [0.0, 0.0, 3.0]}},
    {"scene": {"file": "scene.toml"},
     "camera": {"width": 40, "height": 30, "fov_deg": 60.0, "position": [1.0, 1.0, 1.0], "look_at": [0.0, 0.0, 0.0]},
     "sensor": {"pixel_pitch_um": 3.45, "exposure_s": "auto", "bit_depth": 10, "black_level_dn": 32},
     "isp": {"white_balance": [2.0, 1.0, 1.5]}, "outputs": {"dng": True}, "dataset": {"frames": 3}},
]


def _model_keys(model, prefix="") -> list[str]:
    """Every dotted key of a pydantic model, descending into nested models."""
    keys = []
    for name, field in model.model_fields.items():
        key = f"{prefix}{name}"
        keys.append(key)
        for tp in [field.annotation, *typing.get_args(field.annotation)]:
            if isinstance(tp, type) and issubclass(tp, BaseModel):
                keys += _model_keys(tp, key + ".")
    return keys


CONFIG_KEYS = _model_keys(Config)
OBJECT_FIELDS = list(Scene.model_fields["objects"].annotation.__args__[0].model_fields)
LIGHT_FIELDS = list(Scene.model_fields["lights"].annotation.__args__[0].model_fields)
MATERIAL_FIELDS = list(Scene.model_fields["materials"].annotation.__args__[1].model_fields)
OVERRIDE_KEYS = [f"scene.objects.{obj}.{f}" for obj in ("ball", "tri", "nothing") for f in OBJECT_FIELDS]
NAMES = sorted({k.split(".")[-1] for k in CONFIG_KEYS} | set(OBJECT_FIELDS) | set(LIGHT_FIELDS) | {"ball", "tri"})

# ---------------------------------------------------------------- a TOML writer (tomllib only reads)


def _quote(text: str) -> str:
    """A TOML basic string: JSON's escapes, plus DEL, which TOML forbids raw."""
    return json.dumps(text, ensure_ascii=False).replace("\x7f", "\\u007f")


def toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(v, str):
        return _quote(v)
    if isinstance(v, (dt.datetime, dt.date, dt.time)):
        return v.isoformat()
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    return "{" + ", ".join(f"{_quote(k)} = {toml_value(x)}" for k, x in v.items()) + "}"


def toml_document(doc: dict) -> str:
    return "".join(f"{_quote(k)} = {toml_value(v)}\n" for k, v in doc.items())


# ---------------------------------------------------------------- strategies

keys = st.one_of(st.sampled_from(NAMES), st.text(max_size=8))
scalars = st.one_of(
    st.booleans(),
    st.integers(min_value=-(1 << 63), max_value=(1 << 63) - 1),
    st.sampled_from([0, 1, -1, 2, 3, 16, 17, 64, 16384, 16385, 10**9, 1 << 31]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1e-300, 5e-324, 1e300, 1.7e308, 0.05, 0.5, 1.0, 179.999]),
    st.text(max_size=12),
    st.sampled_from(["auto", "pinhole", "thin_lens", "orthographic", "RGGB", "none", "scene.toml",
                     "triangle.obj", "../x", "a/b", "", "\x00", "x" * 300]),
    st.datetimes(timezones=st.sampled_from([None, dt.timezone.utc, dt.timezone(dt.timedelta(hours=-5, minutes=-30))])),
    st.dates(),
    st.times(),
)
vec3 = st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=3, max_size=3)
values = st.recursive(
    st.one_of(scalars, vec3, st.lists(vec3, min_size=3, max_size=3)),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(keys, inner, max_size=4),
    max_leaves=10,
)
#: values of the right type but any size: these get past the schema into the optics checks
numbers = st.one_of(st.floats(allow_nan=False, allow_infinity=False), st.floats(-10.0, 10.0),
                    st.integers(-(1 << 63), (1 << 63) - 1), st.integers(-3, 100))
plausible = st.one_of(numbers, st.lists(numbers, min_size=3, max_size=3), st.lists(st.lists(numbers, min_size=3, max_size=3), min_size=3, max_size=3))
documents = st.dictionaries(keys, values, max_size=6)
#: half of the random documents name a valid scene, so that they reach the camera checks
random_documents = documents | documents.map(lambda d: {**d, "scene": {"file": "scene.toml"}})


def _leaves(doc: dict, prefix="") -> list[str]:
    """Dotted keys of the values (not tables) in a config dict."""
    out = []
    for k, v in doc.items():
        out += _leaves(v, f"{prefix}{k}.") if isinstance(v, dict) else [f"{prefix}{k}"]
    return out


@st.composite
def mutated_configs(draw):
    """A valid config with a few dotted keys (its own or any) set to random values or deleted."""
    doc = json.loads(json.dumps(draw(st.sampled_from(BASES))))
    for _ in range(draw(st.integers(1, 3))):
        own = _leaves(doc)
        key = draw((st.sampled_from(own) if own else st.nothing()) | st.sampled_from(CONFIG_KEYS + OVERRIDE_KEYS))
        *parents, last = key.split(".")
        node = doc
        for part in parents:
            if not isinstance(node.get(part), dict):
                node[part] = {}
            node = node[part]
        if draw(st.booleans()) and last in node:
            del node[last]
        else:
            node[last] = draw(plausible | values)
    return doc


@st.composite
def mutated_scenes(draw):
    """The valid SCENE with a few object, light or material fields set to random values or deleted."""
    scene = tomllib.loads(SCENE)
    scene["materials"] = {"paint": {"type": "plastic", "color": [0.5, 0.5, 0.5]}}
    scene["objects"][0]["material"] = "paint"
    for _ in range(draw(st.integers(1, 3))):
        # the tables still there (an earlier mutation may have replaced a list or table)
        tables = [(scene, [*Scene.model_fields, "light", "object"])]
        for key, fields in (("objects", OBJECT_FIELDS), ("lights", LIGHT_FIELDS)):
            if isinstance(scene.get(key), list):
                tables += [(item, fields) for item in scene[key] if isinstance(item, dict)]
        if isinstance(scene.get("materials"), dict) and isinstance(scene["materials"].get("paint"), dict):
            tables.append((scene["materials"]["paint"], MATERIAL_FIELDS))
        node, fields = tables[draw(st.integers(0, len(tables) - 1))]
        field = draw(st.sampled_from(fields))
        if draw(st.booleans()) and field in node:
            del node[field]
        else:
            node[field] = draw(plausible | values)
    return scene


# ---------------------------------------------------------------- the property


@pytest.fixture(scope="module")
def folder():
    """A folder with the fuzzed config's scene and mesh (one per module: hypothesis reuses it)."""
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        (d / "scene.toml").write_text(SCENE)
        (d / "triangle.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
        yield d


def check_file(folder: Path, data: bytes, scene: str = "scene.toml"):
    """Load ``data`` as a config: a usable camera or an InputError of ``file: ...`` lines."""
    path = folder / "config.toml"
    path.write_bytes(data)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # a warning would be an extra, unformatted stderr line
            loaded = load_config(path)
    except InputError as e:
        assert e.lines
        prefixes = (f"{path}: ", f"{(folder / scene).resolve()}: ")
        for line in e.lines:
            assert line.startswith(prefixes), line
            assert "\n" not in line and len(line) > len(f"{path}: "), line
        return
    cam = loaded.camera
    assert np.all(np.isfinite(cam.K)) and cam.fx > 0 and cam.fy > 0
    assert np.all(np.isfinite(cam.R)) and np.all(np.isfinite(cam.t))
    # tolerance: the validator accepts |R R^T - I| up to 1e-6; look_at builds R to rounding error
    assert np.allclose(cam.R @ cam.R.T, np.eye(3), atol=1e-6) and np.linalg.det(cam.R) > 0
    assert 1 <= cam.width * cam.height <= 64_000_000
    if cam.model == "thin_lens":
        assert cam.focus_distance_m > cam.focal_length_m and math.isfinite(cam.aperture_diameter_m)


def test_bases_are_valid(folder):
    """The starting points of the mutation fuzz load (else it would only fuzz errors)."""
    for doc in BASES:
        path = folder / "config.toml"
        path.write_text(toml_document(doc))
        load_config(path)


@FUZZ
@given(doc=random_documents)
def test_random_documents(folder, doc):
    check_file(folder, toml_document(doc).encode())


@FUZZ
@given(doc=mutated_configs())
def test_mutated_configs(folder, doc):
    check_file(folder, toml_document(doc).encode())


@settings(FUZZ, max_examples=80)
@given(scene=mutated_scenes())
def test_mutated_scenes(folder, scene):
    (folder / "fuzzed_scene.toml").write_text(toml_document(scene))
    config = json.loads(json.dumps(BASES[1]))
    config["scene"]["file"] = "fuzzed_scene.toml"
    check_file(folder, toml_document(config).encode(), scene="fuzzed_scene.toml")


@settings(FUZZ, max_examples=40)
@given(data=st.binary(max_size=200), where=st.integers(0, 400), base=st.sampled_from(BASES))
def test_random_bytes(folder, data, where, base):
    check_file(folder, data)
    text = toml_document(base).encode()
    check_file(folder, text[:where] + data + text[where:])
