"""Views that see their target: camera.look_at = { object = ..., min_visible_fraction = ... }.

Every frame's visible fraction is measured on the masks the frame itself
wrote (BOP's mask_visib over mask, 64 x 48 pixels), not on the numbers the
view sampler recorded; a target shut inside a closed box cannot be seen
from any pose and its frames are refused with a line naming the key, the
frame and the best try.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from render.dataset import worker
from render.dataset.plan import plan_dataset
from render.dataset.views import NoViewError
from render.dataset.worker import frame_job
from render.errors import ConfigError
from tests.dataset.randomise_scene import SCENE, write_dataset

#: elevations below the floor (-25 degrees) put the floor between camera and target: those tries must fail
VIEW = ('"camera.look_at" = {{ object = "{target}", distance_m = [1.5, 3.0], elevation_deg = [-25.0, 50.0], '
        'min_visible_fraction = {fraction}, min_pixels = 20, tries = {tries}{more} }}')
MASKS = "\n[outputs]\nobject_masks = true\n"

HIDDEN = SCENE + """
[[objects]]
name = "crate"
shape = "box"
size = [0.6, 0.6, 0.6]
position = [-1.0, 0.3, 0.5]
[[objects]]
name = "hidden"
shape = "sphere"
radius = 0.1
position = [-1.0, 0.3, 0.5]
"""


def _png(path):
    import cv2

    return cv2.imread(str(path), cv2.IMREAD_UNCHANGED) > 0


def _dataset(folder, target, fraction=0.7, tries=20, more="", scene=SCENE, frames=5):
    extra = VIEW.format(target=target, fraction=fraction, tries=tries, more=more)
    config = write_dataset(folder, frames=frames, extra=extra, scene=scene)
    config.write_text(config.read_text().replace("[dataset]", MASKS.strip() + "\n[dataset]", 1))
    return plan_dataset(config)


def test_every_frame_sees_its_target_on_its_own_masks(tmp_path):
    plan = _dataset(tmp_path, "[bm]*")  # a glob: the ball or the metal box, one drawn per frame
    names = [o.name for o in plan.frame(0)[1].scene.objects]
    worker._state = None
    out, targets, retried = tmp_path / "out", set(), False
    for index in range(plan.count):
        frame_job(plan, index, out)
        view = json.loads((out / "frames" / f"{index:06d}.json").read_text())["dataset"]["view"]
        (target,) = view["targets"]
        targets.add(target)
        retried |= view["try"] > 0
        gt_id = names.index(target)  # BOP's gt_id is the instance id - 1
        amodal = _png(out / "mask" / f"{index:06d}_{gt_id:06d}.png")
        visible = _png(out / "mask_visib" / f"{index:06d}_{gt_id:06d}.png")
        assert amodal.shape == (48, 64)
        assert visible.sum() >= 20 and visible.sum() / amodal.sum() >= 0.7, (index, target, visible.sum(), amodal.sum())
        assert not np.any(visible & ~amodal)
    assert targets == {"ball", "metal"}
    assert retried  # some first tries failed (a view from under the floor): the constraint was really tested


def test_pick_all_sees_every_target(tmp_path):
    plan = _dataset(tmp_path, "[bm]*", fraction=0.5, more=', pick = "all"', frames=2)
    worker._state = None
    for index in range(plan.count):
        frame_job(plan, index, tmp_path / "out")
        for gt_id in (1, 2):  # ball and metal
            amodal = _png(tmp_path / "out" / "mask" / f"{index:06d}_{gt_id:06d}.png")
            visible = _png(tmp_path / "out" / "mask_visib" / f"{index:06d}_{gt_id:06d}.png")
            assert visible.sum() / amodal.sum() >= 0.5


def test_the_views_follow_the_seed(tmp_path):
    plan = _dataset(tmp_path, "ball", frames=3)
    worker._state = None
    first = [frame_job(plan, i, tmp_path / "a")["sampled"]["camera.position"] for i in (2, 0)]
    worker._state = None  # another worker, frames in another order
    second = [frame_job(plan, i, tmp_path / "b")["sampled"]["camera.position"] for i in (0, 2)]
    assert first == second[::-1] and first[0] != first[1]


def test_a_target_shut_in_a_box_is_refused_after_its_tries(tmp_path):
    plan = _dataset(tmp_path / "refuse", "hidden", tries=6, scene=HIDDEN, frames=2)
    worker._state = None
    with pytest.raises(NoViewError) as e:
        frame_job(plan, 1, tmp_path / "refuse" / "out")
    assert str(e.value).startswith(f"{plan.path}: dataset.vary.\"camera.look_at\": frame 1: no view of hidden in 6 tries ")
    assert "fraction 0.000" in str(e.value)
    assert not (tmp_path / "refuse" / "out" / "frames").exists()  # nothing of the frame was written
    # on_failure = "best": rendered from its best try, which the JSON says did not see it
    best = _dataset(tmp_path / "best", "hidden", tries=3, scene=HIDDEN, frames=1, more=', on_failure = "best"')
    worker._state = None
    frame_job(best, 0, tmp_path / "best" / "out")
    view = json.loads((tmp_path / "best" / "out" / "frames" / "000000.json").read_text())["dataset"]["view"]
    assert view["met"] is False and view["visible_fraction"] == [0.0]


@pytest.mark.parametrize("extra, message", [
    ('"camera.look_at" = { object = "nothing*", distance_m = 2.0 }', "dataset.vary.\"camera.look_at\".object: 'nothing*' matches no object of the scene"),
    ('"camera.up" = { object = "ball", distance_m = 2.0 }', "a table with object places the camera: use it for 'camera.look_at'"),
    ('"camera.look_at" = { object = "ball", distance_m = [3.0, 2.0] }', "distance_m must be > 0 with lo <= hi"),
    ('"camera.look_at" = { object = "ball", distance_m = 2.0 }\n"camera.position" = { uniform = [[0.0, 1.0, 3.0], [0.1, 1.0, 3.0]] }',
     "camera.position is set by the view of camera.look_at"),
])
def test_bad_views_are_refused(tmp_path, extra, message):
    config = write_dataset(tmp_path, frames=2, extra=extra)
    with pytest.raises(ConfigError) as e:
        plan_dataset(config)
    assert any(line.startswith(f"{config}: ") and message in line for line in e.value.lines), e.value.lines
