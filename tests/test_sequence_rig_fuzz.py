"""Fuzz the ``[sequence]`` and ``[rig]`` tables: whatever they hold, no traceback.

The config fuzz (tests/test_config_fuzz.py) starts from single-camera
configs, so a mutation of a sequence or rig key mostly meets a table that
is not there. Here the valid bases are a sequence (camera and object
keyframes, spline interpolation, flow) and a stereo rig (a body pose, two
cameras with ``t_rig``, disparity). Each drawn case changes 1-3 of their
keys, half the time to a value of that key's own kind and range (so that
the interpolation, the keyframe checks and the rig's stereo geometry are
reached), otherwise to any value or by removing it. The property, as in the
config fuzz: ``load_config`` returns a usable camera (finite K, a rotation),
or raises an :class:`~render.errors.InputError` whose every line names the
config or its scene file. Derandomized.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.test_config_fuzz import load_or_refusal, plausible, scene_folder, toml_document, values

FUZZ = settings(max_examples=100, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

SEQUENCE = {
    "scene": {"file": "scene.toml"},
    "camera": {"model": "pinhole", "width": 32, "height": 24, "fov_deg": 40.0, "position": [0.0, 0.0, 4.0], "look_at": [0.0, 0.0, 0.0]},
    "render": {"spp": 2, "max_depth": 2},
    "outputs": {"flow": True},
    "sequence": {"fps": 10.0, "frames": 5, "interpolation": "spline",
                 "camera": [{"time_s": 0.0, "position": [-0.5, 0.0, 4.0], "look_at": [0.0, 0.0, 0.0]},
                            {"time_s": 0.2, "position": [0.0, 0.2, 3.8], "look_at": [0.0, 0.0, 0.0]},
                            {"time_s": 0.4, "position": [0.5, 0.0, 4.0], "look_at": [0.0, 0.0, 0.0]}],
                 "objects": {"ball": [{"time_s": 0.0, "position": [0.3, 0.0, 0.0], "rotation_deg": [0.0, 0.0, 0.0]},
                                      {"time_s": 0.4, "position": [-0.3, 0.0, 0.0], "rotation_deg": [0.0, 0.0, 90.0]}]}},
}
RIG = {
    "scene": {"file": "scene.toml"},
    "rig": {"position": [0.0, 0.0, 4.0], "look_at": [0.0, 0.0, 0.0],
            "cameras": [{"name": "left", "width": 32, "height": 24, "fov_deg": 45.0, "t_rig": [0.0, 0.0, 0.0]},
                        {"name": "right", "width": 32, "height": 24, "fov_deg": 45.0, "t_rig": [-0.12, 0.0, 0.0]}]},
    "render": {"spp": 2},
    "outputs": {"disparity": True},
}

vec3 = st.lists(st.floats(-5.0, 5.0), min_size=3, max_size=3)
#: (path inside the base, values of that key's own kind and range)
IN_RANGE = {
    "sequence": [
        (("sequence", "fps"), st.sampled_from([1e-3, 1.0, 24.0, 1e4]) | st.floats(0.01, 240.0)),
        (("sequence", "frames"), st.integers(1, 8)),
        (("sequence", "duration_s"), st.floats(0.0, 1.0)),
        (("sequence", "interpolation"), st.sampled_from(["spline", "linear"])),
        (("sequence", "camera", 0, "time_s"), st.floats(-1.0, 1.0)),
        (("sequence", "camera", 1, "time_s"), st.sampled_from([0.0, 0.4]) | st.floats(-1.0, 1.0)),
        (("sequence", "camera", 1, "position"), vec3),
        (("sequence", "camera", 2, "look_at"), vec3),
        (("sequence", "camera", 1, "up"), vec3),
        (("sequence", "objects", "ball", 0, "time_s"), st.floats(-1.0, 1.0)),
        (("sequence", "objects", "ball", 1, "rotation_deg"), st.lists(st.floats(-720.0, 720.0), min_size=3, max_size=3)),
        (("sequence", "objects", "ball", 1, "position"), vec3),
        (("sequence", "objects", "nothing"), st.just([{"time_s": 0.0, "position": [0.0, 0.0, 0.0]}])),
        (("sensor", "exposure_s"), st.floats(1e-6, 0.5)),
        (("camera", "motion"), st.just({"linear_velocity_mps": [1.0, 0.0, 0.0]})),
        (("outputs", "object_masks"), st.booleans()),
    ],
    "rig": [
        (("rig", "position"), vec3),
        (("rig", "look_at"), vec3),
        (("rig", "cameras", 1, "t_rig"), vec3),
        (("rig", "cameras", 1, "R_rig"), st.sampled_from([np.eye(3).tolist(), [[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]],
                                                         [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]]])),
        (("rig", "cameras", 1, "name"), st.sampled_from(["left", "right", "", "a/b", "x" * 200])),
        (("rig", "cameras", 1, "width"), st.integers(1, 64)),
        (("rig", "cameras", 0, "fov_deg"), st.floats(1.0, 170.0)),
        (("rig", "cameras", 1, "fx"), st.floats(1.0, 1e3)),
        (("rig", "cameras", 1, "model"), st.sampled_from(["pinhole", "thin_lens", "fisheye", "orthographic", "equirectangular", "lens"])),
        (("rig", "cameras", 1, "sensor"), st.just({"read_noise_e": 2.0})),
        (("rig", "cameras"), st.just([])),
        (("outputs", "disparity"), st.booleans()),
        (("camera",), st.just({"width": 8, "height": 8, "fov_deg": 40.0})),
    ],
}


@pytest.fixture(scope="module")
def folder():
    with scene_folder() as d:
        yield d


def _set(doc, path, value, delete=False):
    node = doc
    for part in path[:-1]:
        if isinstance(node, list):
            if not (isinstance(part, int) and part < len(node)):
                return
        elif not isinstance(node.get(part), (dict, list)):
            node[part] = {}
        node = node[part]
    last = path[-1]
    if isinstance(node, list):
        if isinstance(last, int) and last < len(node):
            if delete:
                del node[last]
            else:
                node[last] = value
    elif isinstance(node, dict):
        if delete:
            node.pop(last, None)
        else:
            node[last] = value


@st.composite
def mutated(draw):
    kind = draw(st.sampled_from(sorted(IN_RANGE)))
    doc = json.loads(json.dumps(SEQUENCE if kind == "sequence" else RIG))
    for _ in range(draw(st.integers(1, 3))):
        path, own = draw(st.sampled_from(IN_RANGE[kind]))
        how = draw(st.integers(0, 3))
        if how <= 1:
            _set(doc, path, draw(own))
        elif how == 2:
            _set(doc, path, None, delete=True)
        else:
            _set(doc, path, draw(plausible | values))
    return doc


def check(folder: Path, doc: dict):
    path = folder / "config.toml"
    path.write_text(toml_document(doc))
    loaded = load_or_refusal(path, [(folder / "scene.toml").resolve()], warning=RuntimeWarning)
    if loaded is None:
        return None
    cams = [c.loaded.camera for c in loaded.rig] if loaded.rig is not None else [loaded.camera]
    for cam in cams:
        assert np.all(np.isfinite(cam.K)) and np.all(np.isfinite(cam.R)) and np.all(np.isfinite(cam.t))
        assert np.allclose(cam.R @ cam.R.T, np.eye(3), atol=1e-6)
    return loaded


def test_the_bases_load(folder):
    seq = check(folder, SEQUENCE)
    assert seq is not None and seq.sequence is not None and seq.sequence.count == 5
    rig = check(folder, RIG)
    assert rig is not None and [c.name for c in rig.rig] == ["left", "right"]


@FUZZ
@given(doc=mutated())
def test_mutated_sequences_and_rigs(folder, doc):
    check(folder, doc)
