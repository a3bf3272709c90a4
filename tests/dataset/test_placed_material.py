"""Materials of placed assets varied per object per frame: ``"placement.groups.<name>.material.<field>"``.

A small dataset (64 x 48, 8 spp) scatters the shipped mug and blob (group
``targets``: base colour by ``hsv``, roughness and metallic by ``uniform``)
and the shipped ring (group ``rings``: a base colour image drawn from a
folder by ``files``) on a grey floor under a constant sky and a directional
sun. References: a fresh load of the frame's scene in which every placed
object is a plain scene object (an instance) whose ``material`` is a
principled material with the drawn values and the file's other values,
rendered with the same samples: each object's mean radiance agrees within
its Monte Carlo standard error; the drawn values recomputed from the seed;
Dr.Jit's kernel history.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import drjit as dr
import numpy as np
import pytest
from PIL import Image

from render.dataset import worker
from render.dataset.placed import arrange
from render.dataset.placed_materials import FIELDS
from render.dataset.plan import plan_dataset
from render.dataset.worker import frame_job
from render.errors import ConfigError
from render.placement.place import place
from render.scene.asset_nodes import object_asset
from render.scene.description import Object
from render.seeds import FrameSeeds
from tests.helpers import ROOT, engine, read_exr, write

W, H = 64, 48
FRAMES = 3
TARGETS = [str(ROOT / "assets" / a) for a in ("mug.glb", "blob_000.glb")]
RING = str(ROOT / "assets" / "ring.glb")
BASE = "placement.groups.targets.material.base_color"
ROUGH = "placement.groups.targets.material.roughness"
METAL = "placement.groups.targets.material.metallic"
IMAGE = "placement.groups.rings.material.base_color.file"

SCENE = """
[[objects]]
name = "floor"
shape = "rectangle"
size = [2.0, 2.0]
rotation_deg = [-90.0, 0.0, 0.0]
position = [0.0, 0.75, 0.0]  # a table's height: parked slots (1e-6 scale, 1 mm under it) lie far from the origin
material = { type = "diffuse", color = [0.5, 0.5, 0.5] }
[[lights]]
name = "sky"
type = "constant"
radiance = [0.5, 0.5, 0.5]
[[lights]]
name = "sun"
type = "directional"
direction = [0.3, -1.0, -0.2]
irradiance = [3.0, 3.0, 3.0]
"""


def _config(folder: Path, vary: str | None = None) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    write(folder / "scene.toml", SCENE)
    (folder / "tex").mkdir(exist_ok=True)
    for i, rgb in enumerate([(220, 40, 30), (30, 200, 60)]):  # two striped images, easy to tell apart
        a = np.zeros((16, 16, 3), np.uint8)
        a[:] = rgb
        a[::4] = 255
        Image.fromarray(a).save(folder / "tex" / f"t{i}.png")
    if vary is None:
        vary = f"""
        "{BASE}" = {{ hsv = {{ hue_deg = [0.0, 360.0], saturation = [0.5, 1.0], value = [0.3, 0.9] }} }}
        "{ROUGH}" = {{ uniform = [0.1, 0.9] }}
        "{METAL}" = {{ uniform = [0.0, 1.0] }}
        "{IMAGE}" = {{ files = "tex/*.png" }}
        """
    return write(folder / "ds.toml", f"""
        seed = 7
        [scene]
        file = "scene.toml"
        [camera]
        width = {W}
        height = {H}
        fx = 70.0
        position = [0.0, 1.25, 0.34]
        look_at = [0.0, 0.75, 0.0]
        up = [0.0, 1.0, 0.0]
        [render]
        spp = 8
        max_depth = 3
        [placement]
        method = "scatter"
        support = "floor"
        region = {{ min = [-0.17, 0.74, -0.11], max = [0.17, 0.76, 0.11] }}
        [[placement.groups]]
        name = "targets"
        assets = {json.dumps(TARGETS)}
        count = [2, 3]
        [[placement.groups]]
        name = "rings"
        assets = ["{RING}"]
        count = [2, 2]
        [dataset]
        frames = {FRAMES}
        [dataset.vary]
        {vary}
        """)


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "render.cli", *map(str, args)], capture_output=True, text=True, timeout=300,
                          env={**os.environ, "PYTHONPATH": str(ROOT)})


def _radiance(out: Path, index: int) -> np.ndarray:
    exr = read_exr(out / "frames" / f"{index:06d}.exr")
    return np.stack([exr["R"], exr["G"], exr["B"]], axis=-1)


def _sampled(out: Path, index: int) -> dict:
    return json.loads((out / "frames" / f"{index:06d}.json").read_text())["dataset"]["sampled"]


def _file_material(file: str) -> dict:
    """The scene-format principled material of a shipped file's one material (its numbers; its base colour texture left out)."""
    (mat,) = object_asset(Path(file), "m", None).materials
    return {"type": "principled", "roughness": mat.roughness, "metallic": mat.metallic, "specular": mat.specular}


def _fresh(plan, index: int, sampled: dict, own: bool = True):
    """A fresh load of frame ``index``'s scene: its placed objects plain scene objects with the drawn materials (``own = False``: the files').

    Returns the radiance (H, W, 3) and that load's own ground truth (its ray casts: ``id``, ``Z``, ...).
    """
    _, loaded = plan.frame(index)
    objects = []
    for o in place(plan.placement.plan, plan.seed, index).objects:
        table = o.scene_object()
        if own:
            material = _file_material(str(o.file))
            if o.group == "targets":
                material.update(base_color=sampled[BASE][o.name], roughness=sampled[ROUGH][o.name], metallic=sampled[METAL][o.name])
            else:
                material["base_color"] = {"type": "image", "file": sampled[IMAGE][o.name]}
            table["material"] = material
        objects.append(Object.model_validate(table))
    fixed = len(loaded.scene.objects)
    loaded = loaded.with_scene(loaded.scene.model_copy(update={"objects": [*loaded.scene.objects, *objects]}))
    fresh = engine(loaded)
    counts = fresh.pass_counts(loaded.cfg.render.spp)
    gt = fresh.ground_truth()
    gt["placed"] = np.where(gt["id"] > fixed, gt["id"], 0)  # the placed objects' ids, 0 elsewhere
    return fresh.radiance(counts, FrameSeeds(plan.seed, index).mitsuba(len(counts))), gt


def _z(image: np.ndarray, ref: np.ndarray, ids: np.ndarray) -> np.ndarray:
    """Per placed object (rows) and channel, |mean difference| over its pixels in units of that mean's standard error.

    The pool's slots are world-space meshes, the fresh load's objects instances: the same geometry rounded another
    way, so a sample's path may part from the other's (a grazing hit, an offset ray), each pixel's difference a
    zero-mean noise when the materials agree. Its standard error is estimated from the differences' own spread.
    """
    rows = []
    for i in np.unique(ids[ids > 0]):
        d = (image - ref)[ids == i]
        if len(d) >= 20:  # enough pixels for a spread to mean something
            rows.append(np.abs(d.mean(0)) / (d.std(0, ddof=1) / np.sqrt(len(d)) + 1e-7))
    return np.array(rows)


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("placed_material")


def test_drawn_materials_are_rendered_with_no_kernel_after_the_first_frame(folder):
    """Frames 0, 2, 1 on one worker's pool: no new kernel after frame 0, and each frame equals a fresh load of its drawn materials."""
    plan = plan_dataset(_config(folder / "kernels"))
    assert sorted(plan.placed_materials.vary) == ["rings", "targets"]
    out = folder / "kernels" / "out"
    worker._state = None
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    try:
        frame_job(plan, 0, out)
        dr.kernel_history()  # reading the history clears it
        for index in (2, 1):  # out of order: each frame re-sets slots last set for another frame
            frame_job(plan, index, out)
            kernels = [k for k in dr.kernel_history() if k["type"] == dr.KernelType.JIT]
            assert len(kernels) >= 3  # beauty, ground truth, ... were launched and recorded
            fresh = [k for k in kernels if not k["cache_hit"] or k["cache_disk"]]
            assert not fresh, (index, fresh)
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, False)
    drawn = [_sampled(out, i) for i in range(FRAMES)]
    # every placed object of a frame has its own draw (2 or 3 targets, 2 rings), and the draws differ between objects
    for d in drawn:
        assert set(d) == {BASE, ROUGH, METAL, IMAGE} and 2 <= len(d[BASE]) <= 3 and list(d[IMAGE]) == ["rings/0", "rings/1"]
        assert len({tuple(c) for c in d[BASE].values()}) == len(d[BASE])
    assert len({f for d in drawn for f in d[IMAGE].values()}) == 2  # both images are swapped in
    for index in (1, 2):
        image = _radiance(out, index)
        ref, gt = _fresh(plan, index, drawn[index])
        # the same geometry: ids (the room's and the placed objects' in the frame's order) and depths of the first hits.
        # A differing id needs a pixel centre within float32 rounding of an edge; the pool's slots are re-posed from the
        # asset frame (a slot parked 1e-6 small at y = 0.75 m keeps too few bits to be re-posed from its own vertices)
        exr = read_exr(out / "frames" / f"{index:06d}.exr")
        same = exr["mask.ID"] == gt["id"]
        assert same.mean() > 0.998, (index, same.mean())
        both = same & np.isfinite(gt["Z"]) & (gt["id"] > 0)
        np.testing.assert_allclose(exr["Z"][both], gt["Z"][both], rtol=1e-5)
        ids = gt["placed"]
        z = _z(image, ref, ids)
        # 4 objects or so x 3 channels x 2 frames: a false alarm at 5 standard errors has odds of about 1e-5
        assert len(z) >= 2 and z.max() < 5.0, (index, z)
        # negative control: the files' own materials are told apart, object by object (the check above can fail)
        other, _ = _fresh(plan, index, drawn[index], own=False)
        assert (_z(image, other, ids).max(1) > 5.0).all(), (index, _z(image, other, ids))


def test_draws_follow_the_seed_on_two_workers(folder):
    """Two workers (frames in another order, in other processes) write the same bytes as one; the draws are the seed's alone."""
    config = _config(folder / "workers")
    one, two = folder / "workers" / "one", folder / "workers" / "two"
    for out, n in ((one, 1), (two, 2)):
        p = _cli("dataset", config, "--out", out, "--workers", n)
        assert p.returncode == 0, p.stderr
    files = sorted(p.relative_to(one) for p in (one / "frames").rglob("*") if p.suffix in (".png", ".exr"))
    assert len(files) == 2 * FRAMES
    assert all((one / f).read_bytes() == (two / f).read_bytes() for f in files)
    for i in range(FRAMES):
        assert _sampled(one, i) == _sampled(two, i)
    # the draws are what the seed gives (FrameSeeds.vary_rng of "<key>[<object>]"), not the worker's history
    from render.dataset.sampling import draw

    plan = plan_dataset(config)
    key, spec = plan.placed_materials.vary["targets"]["roughness"]
    for i in range(FRAMES):
        for name, value in _sampled(one, i)[ROUGH].items():
            assert value == draw(spec, FrameSeeds(plan.seed, i).vary_rng(f"{key}[{name}]"))
    other = plan_dataset(write(folder / "workers" / "seed8.toml", config.read_text().replace("seed = 7", "seed = 8", 1)))
    assert draw(spec, FrameSeeds(other.seed, 0).vary_rng(f"{key}[targets/0]")) != _sampled(one, 0)[ROUGH]["targets/0"]


TWO_MATERIALS_OBJ = """mtllib two.mtl
v -0.05 0 -0.05
v 0.05 0 -0.05
v 0.05 0 0.05
v -0.05 0 0.05
v 0.05 0.05 -0.05
v 0.05 0.05 0.05
usemtl red
f 1 3 2
f 1 4 3
usemtl green
f 2 3 6
f 2 6 5
"""
TWO_MATERIALS_MTL = """newmtl red
Kd 0.8 0.1 0.1
Pr 0.2
Pm 0.0
newmtl green
Kd 0.1 0.8 0.1
Pr 0.7
Pm 0.0
"""


def test_every_material_of_a_file_takes_the_draw_and_keeps_the_rest(folder):
    """A file of two materials (an OBJ's two ``usemtl``): both BSDFs take the drawn colour, each keeps its own roughness."""
    from render.scene.asset_nodes import object_asset

    work = folder / "two"
    work.mkdir()
    (work / "two.obj").write_text(TWO_MATERIALS_OBJ)
    (work / "two.mtl").write_text(TWO_MATERIALS_MTL)
    config = _config(work, f'"{BASE}" = {{ hsv = {{ hue_deg = [0.0, 360.0], saturation = [0.5, 1.0], value = [0.3, 0.9] }} }}')
    config.write_text(config.read_text().replace(json.dumps(TARGETS), json.dumps([str(work / "two.obj")])))
    plan = plan_dataset(config)
    worker._state = None
    frame_job(plan, 0, work / "out")
    drawn = _sampled(work / "out", 0)[BASE]
    eng = worker._state.pipelines[0].engine
    params = eng.mi.traverse(eng.scene)
    _, loaded = plan.frame(0)
    shown = {name: iid for iid, name in arrange(plan.placement, loaded, plan.seed, 0, []).shown.items()}  # the slots frame 0 shows
    file_roughness = [m.roughness for m in object_asset(work / "two.obj", "m", None).materials]
    assert sorted(file_roughness) == [0.2, 0.7]  # the MTL's Pr, as the reader has them
    for name, rgb in drawn.items():
        iid = shown[name]
        colours = [np.asarray(params[f"obj{iid}_mesh{k}.bsdf.base_color.value"], float).ravel() for k in (0, 1)]
        roughness = sorted(float(np.asarray(params[f"obj{iid}_mesh{k}.bsdf.roughness.value"]).ravel()[0]) for k in (0, 1))
        for c in colours:  # float32 parameters
            np.testing.assert_allclose(c, rgb, rtol=1e-6)
        np.testing.assert_allclose(roughness, sorted(file_roughness), rtol=1e-6)


BAD = [
    ('"placement.groups.cups.material.roughness" = { uniform = [0.1, 0.9] }',
     '"placement.groups.cups.material.roughness": no placement group named \'cups\' (groups: \'targets\', \'rings\')'),
    ('"placement.groups.targets.material.ior" = { uniform = [1.3, 1.6] }',
     f'"placement.groups.targets.material.ior": a placed object\'s material cannot take \'ior\' (it varies {", ".join(FIELDS)})'),
    ('"placement.groups.rings.material.base_color.file" = { files = "nothing/*.png" }',
     '"placement.groups.rings.material.base_color.file".files: \'nothing/*.png\' matches no file'),
    ('"placement.groups.targets.material.roughness" = { uniform = [0.5, 1.5] }',
     '"placement.groups.targets.material.roughness": roughness takes values in [0, 1]'),
    ('"placement.groups.targets.material.base_color" = { normal = [[0.5, 0.5, 0.5], [0.1, 0.1, 0.1]] }',
     '"placement.groups.targets.material.base_color": base_color takes hsv or uniform or choice, not normal'),
    ('"placement.groups.targets.material.roughness" = { files = "tex/*.png" }',
     '"placement.groups.targets.material.roughness": roughness takes numbers, not files'),
    ('"placement.groups.targets.position" = { uniform = [0.0, 1.0] }',
     '"placement.groups.targets.position": only placement.groups.<name>.material.<field> keys of a placement vary'),
]


@pytest.mark.parametrize("vary, message", BAD, ids=["group", "field", "empty-glob", "range", "distribution", "files", "not-material"])
def test_bad_material_keys_are_one_line(folder, vary, message):
    config = _config(folder / "bad", vary)
    with pytest.raises(ConfigError) as e:
        plan_dataset(config)
    assert len(e.value.lines) == 1 and e.value.lines[0].startswith(f"{config}: dataset.vary.{message}"), e.value.lines


@pytest.mark.parametrize("command", ["dataset", "check"])
def test_bad_material_key_exits_2_and_writes_nothing(folder, command):
    config = _config(folder / command, BAD[0][0])
    out = folder / command / "out"
    p = _cli(command, config, *(("--out", out) if command == "dataset" else ()))
    assert p.returncode == 2 and not out.exists(), p.stderr
    assert p.stderr.strip().splitlines() == [f"{config}: dataset.vary.{BAD[0][1]}"], p.stderr
