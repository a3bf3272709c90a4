"""Which per-frame object changes a loaded scene takes (render.dataset.scene_diff), checked against a reload.

``object_changes`` must accept exactly the changes that Mitsuba can apply as
data (pose, area-emitter radiance, RGB colour of a diffuse, plastic or
principled material) and refuse every other with the key ``scene.objects.<name>.<field>``.
The reference for "can take it without reloading": the accepted changes
applied to a loaded engine (``Engine.set_objects``) give the same ground truth
and the same image as a fresh load of the changed scene.
"""

from __future__ import annotations

import numpy as np
import pytest

from render.config import validate_frame
from render.dataset.scene_diff import object_changes
from render.errors import KeyedError
from render.scene.description import Scene
from render.seeds import FrameSeeds
from tests.helpers import engine

BASE = {
    "materials": {"paint": {"type": "plastic", "color": [0.2, 0.6, 0.3]}},
    "objects": [
        {"name": "ball", "shape": "sphere", "radius": 0.3, "position": [-0.4, 0.0, 3.0], "material": "paint"},
        {"name": "crate", "shape": "box", "size": [0.4, 0.4, 0.4], "position": [0.45, 0.1, 3.2],
         "material": {"type": "diffuse", "color": [0.7, 0.7, 0.7]}},
        {"name": "lamp", "shape": "rectangle", "size": [3.0, 3.0], "position": [0.0, -2.0, 3.0], "rotation_deg": [-90.0, 0.0, 0.0],
         "emitter": {"radiance": [4.0, 4.0, 4.0]}},
        {"name": "mirror", "shape": "disk", "radius": 0.2, "position": [0.0, 0.5, 3.5], "material": {"type": "conductor", "metal": "Au"}},
        {"name": "runner", "shape": "sphere", "radius": 0.1, "position": [0.0, 0.6, 2.0], "velocity_mps": [1.0, 0.0, 0.0]},
        {"name": "vase", "shape": "cylinder", "radius": 0.15, "length": 0.4, "position": [-0.5, -0.5, 3.0], "rotation_deg": [-90.0, 0.0, 0.0],
         "material": {"type": "principled", "base_color": [0.6, 0.3, 0.1], "opacity": 0.8, "two_sided": True}},
    ],
    "lights": [{"type": "constant", "radiance": [0.2, 0.2, 0.2]}],
}


def scene(**changes) -> Scene:
    """BASE with ``{object name: {field: value}}`` applied, as [scene.objects] overrides are."""
    import copy

    raw = copy.deepcopy(BASE)
    for obj in raw["objects"]:
        obj.update(changes.get(obj["name"], {}))
    return Scene.model_validate(raw)


ACCEPTED = {
    "position": {"ball": {"position": [-0.3, 0.1, 2.9]}},
    "rotation and scale": {"crate": {"rotation_deg": [10.0, 30.0, 0.0], "scale": 1.2}},
    "emitter radiance": {"lamp": {"emitter": {"radiance": [1.0, 2.0, 3.0]}}},
    "diffuse colour": {"crate": {"material": {"type": "diffuse", "color": [0.1, 0.8, 0.2]}}},
    "principled base colour": {"vase": {"material": {"type": "principled", "base_color": [0.1, 0.4, 0.7], "opacity": 0.8, "two_sided": True}}},
    "principled roughness": {"vase": {"material": {"type": "principled", "base_color": [0.6, 0.3, 0.1], "opacity": 0.8, "two_sided": True,
                                                   "roughness": 0.2}}},
}


@pytest.mark.parametrize("what", sorted(ACCEPTED))
def test_data_changes_are_accepted(what):
    changes = object_changes(scene(), scene(**ACCEPTED[what]))
    names = set(ACCEPTED[what])
    assert {obj.name for obj, _ in changes.values()} == names
    after = scene(**ACCEPTED[what])
    for iid, (obj, material) in changes.items():
        assert after.objects[iid - 1] == obj  # the 1-based instance id of that object, and its new state
        assert material == after.material_of(obj)


def test_nothing_changed_is_no_change():
    assert object_changes(scene(), scene()) == {}


REFUSED = [
    ({"ball": {"radius": 0.4}}, "scene.objects.ball.radius"),
    ({"crate": {"size": [0.4, 0.5, 0.4]}}, "scene.objects.crate.size"),
    ({"crate": {"shape": "sphere", "radius": 0.2, "size": None}}, "scene.objects.crate.radius"),
    ({"ball": {"emitter": {"radiance": [1.0, 1.0, 1.0]}}}, "scene.objects.ball.emitter"),  # an emitter added
    ({"lamp": {"emitter": None}}, "scene.objects.lamp.emitter"),  # one removed
    ({"crate": {"material": {"type": "plastic", "color": [0.7, 0.7, 0.7]}}}, "scene.objects.crate.material"),
    ({"crate": {"material": {"type": "diffuse", "color": [0.7, 0.7, 0.7], "two_sided": True}}}, "scene.objects.crate.material"),
    ({"crate": {"material": {"type": "diffuse", "color": {"type": "checkerboard", "square_m": 0.1}}}}, "scene.objects.crate.material"),
    ({"mirror": {"material": {"type": "conductor", "metal": "Cu"}}}, "scene.objects.mirror.material"),
    ({"vase": {"material": {"type": "principled", "base_color": [0.6, 0.3, 0.1], "opacity": 0.8, "two_sided": True,
                            "metallic": 0.5}}}, "scene.objects.vase.material"),
    ({"runner": {"position": [0.0, 0.7, 2.0]}}, "scene.objects.runner.position"),  # posed by its velocity
    ({"runner": {"velocity_mps": [2.0, 0.0, 0.0]}}, "scene.objects.runner.velocity_mps"),
]


@pytest.mark.parametrize("change, key", REFUSED, ids=[k + ":" + next(iter(next(iter(c.values())))) for c, k in REFUSED])
def test_changes_that_need_a_reload_are_refused_with_their_key(change, key):
    with pytest.raises(KeyedError) as e:
        object_changes(scene(), scene(**change))
    assert e.value.key == key
    assert "reload" in e.value.message or "velocity" in e.value.message


def test_a_changed_named_material_counts_for_the_objects_that_use_it():
    before, after = scene(), scene()
    after.materials["paint"] = after.materials["paint"].model_copy(update={"color": [0.9, 0.1, 0.1]})
    changes = object_changes(before, after)
    assert [obj.name for obj, _ in changes.values()] == ["ball"]
    after.materials["paint"] = after.materials["paint"].model_copy(update={"ior": 1.7})
    with pytest.raises(KeyedError) as e:
        object_changes(before, after)
    assert e.value.key == "scene.objects.ball.material"


# ------------------------------------------------------------ the reference: a fresh load
def frame(tmp_path, name, description: Scene):
    path = tmp_path / f"{name}.toml"
    path.write_text(_toml(description))
    raw = {"scene": {"file": str(path)},
           "camera": {"width": 48, "height": 36, "fx": 45.0, "position": [0.0, 0.0, 0.0], "look_at": [0.0, 0.0, 1.0]},
           "render": {"spp": 4, "max_depth": 3}}
    return validate_frame(tmp_path / f"{name}_cfg.toml", raw)


def _toml(s: Scene) -> str:
    import json

    def value(v):
        return "{" + ", ".join(f"{k} = {value(x)}" for k, x in v.items()) + "}" if isinstance(v, dict) else json.dumps(v)

    # defaults left out, as a scene file leaves them: a light's sunsky-only keys are refused on other lights when given
    data = s.model_dump(exclude_none=True, exclude_defaults=True, exclude={"path"})
    out = "".join(f"[materials.{k}]\n" + "".join(f"{f} = {value(x)}\n" for f, x in m.items()) for k, m in data.get("materials", {}).items())
    for table in ("objects", "lights"):
        out += "".join(f"\n[[{table}]]\n" + "".join(f"{f} = {value(x)}\n" for f, x in o.items()) for o in data.get(table, []))
    return out


def test_accepted_changes_applied_in_place_equal_a_reload(tmp_path):
    changed = {}
    for change in ACCEPTED.values():
        for name, fields in change.items():
            changed.setdefault(name, {}).update(fields)
    before, after = scene(), scene(**changed)
    changes = object_changes(before, after)
    assert len(changes) == 4  # ball, crate, lamp, vase

    live = engine(frame(tmp_path, "before", before))
    live.set_objects(changes)
    fresh = engine(frame(tmp_path, "after", after))
    a, b = live.ground_truth(), fresh.ground_truth()
    assert (a["id"] != b["id"]).mean() < 0.002  # a pixel or two on an outline, decided by float32 rounding
    same = (a["id"] == b["id"]) & np.isfinite(a["Z"])
    z_err = np.max(np.abs(a["Z"][same] / b["Z"][same] - 1))
    seeds = FrameSeeds(1).mitsuba(1)
    img_a, img_b = live.radiance(live.pass_counts(4), seeds), fresh.radiance(fresh.pass_counts(4), seeds)
    diff = np.abs(img_a.astype(float) - img_b) / np.maximum(np.abs(img_b), 1e-3)
    print(f"in place vs reload: {(a['id'] != b['id']).sum()} ids differ, Z rel. {z_err:.1e} (limit 1e-5), "
          f"radiance: median rel. difference {np.median(diff):.1e}, {np.mean(diff > 1e-3):.2%} of values beyond 1e-3 (limit 1 %)")
    # the box is re-posed from its float32 vertices, the reload builds them afresh: float32 rounding apart
    assert z_err < 1e-5
    # same samples through the same scene data: the images agree but where a float32 difference in a
    # vertex turned a ray (outline pixels and what they reflect); measured: identical
    assert np.mean(diff > 1e-3) < 0.01
    assert np.abs(img_a.mean(axis=(0, 1)) / img_b.mean(axis=(0, 1)) - 1).max() < 1e-3
