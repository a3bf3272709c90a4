"""Physics placement: 10-20 meshes dropped into a bin lie without interpenetrating and stay at rest.

The checks use the render meshes as trimesh reads them from the files, not
the convex parts the engine collided: a convex decomposition that did not
cover its mesh, a contact that sinks, a pose reported about the wrong
origin would all show as a render mesh inside another.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from render.placement.config import PlacementError
from render.placement.physics import simulate
from render.placement.place import load_placement, place
from tests.placement.shapes import COARSE, penetration_m, world_mesh

#: the acceptance limit (issue 23): no render mesh 1 mm inside another or inside the support
TOL_M = 1e-3
#: and no object moves more than 1 mm or turns more than 1 degree in one more second
REST_M, REST_DEG = 1e-3, 1.0


def bin_table(**extra) -> dict:
    return {"method": "physics", "support": "bin", "region": {"min": [-0.1, 0.68, -0.1], "max": [0.1, 1.7, 0.1]},
            "decomposition": COARSE, **extra,
            "groups": [{"name": "parts", "assets": "assets/*.ply", "count": [14, 18], "scale": [0.8, 1.0]}]}


@pytest.fixture(scope="module")
def dropped(bin_scene, asset_dir, cache_dir):
    scene, walls = bin_scene
    plan = load_placement(bin_table(), asset_dir / "config.toml", scene, cache_dir=cache_dir)
    return plan, place(plan, 7, 0), walls


def test_a_heap_of_10_to_20(dropped):
    plan, arr, _ = dropped
    assert 10 <= len(arr.objects) <= 20
    assert arr.report["settled"] and not arr.report["fallen"]
    assert {o.file.name for o in arr.objects} >= {"torus.ply", "ell.ply"}  # the non-convex ones are in the heap
    assert [o.name for o in arr.objects] == [f"parts/{k}" for k in range(len(arr.objects))]
    bottoms = np.array([world_mesh(o).bounds[0][1] for o in arr.objects])
    # a heap, not a layer: some object's lowest point is 1 cm above the floor, so it lies on others
    assert bottoms.max() > 0.5 + 0.01
    # and nothing hovers: the objects on the floor (lowest point within 5 mm) touch it within 1 mm (Bullet's contact
    # margin, half taken back: they rest 0.5 mm above it, less the up to 0.2 mm the thinned hulls lie inside the shrunk ones)
    on_floor = bottoms[bottoms < 0.505]
    assert len(on_floor) >= 5 and np.all(np.abs(on_floor - 0.5) <= 1e-3), on_floor - 0.5


def test_no_render_mesh_inside_another_or_the_bin(dropped):
    _, arr, walls = dropped
    meshes = [world_mesh(o) for o in arr.objects]
    worst = 0.0
    for (i, a), (j, b) in itertools.permutations(enumerate(meshes), 2):
        worst = max(worst, penetration_m(a, b, seed=i))
    for i, a in enumerate(meshes):
        for wall in walls:
            worst = max(worst, penetration_m(a, wall, seed=i))
    assert worst <= TOL_M, f"{worst * 1e3:.3f} mm"


#: the bin heaps re-simulated (seed 7): frame 0 is the heap above; in frame 4 the first restart check fails and the
#: drop goes on to a rest that holds; frame 2's checks fail until settle_s (bench/rest.py)
REST_FRAMES = (0, 1, 2, 3, 4)


@pytest.fixture(scope="module")
def heaps(dropped, bin_scene, asset_dir, cache_dir):
    """The bin heaps of REST_FRAMES, an unsettled one kept as it lies (``unsettled = "render"``) so that it can be looked at."""
    plan = load_placement(bin_table(unsettled="render"), asset_dir / "config.toml", bin_scene[0], cache_dir=cache_dir)
    return plan, {f: dropped[1] if f == 0 else place(plan, 7, f) for f in REST_FRAMES}


def one_second_later(arr, support, spec) -> tuple[float, float]:
    """The largest displacement of a render-mesh vertex (m) and turn (deg) in 1 s more from ``arr``'s poses, in a fresh world (no rest test)."""
    poses = [o.pose for o in arr.objects]
    later = simulate(arr.bodies, poses, support, 1.0, time_step_s=spec.time_step_s, solver_iterations=spec.solver_iterations, rest_speed_mps=None)
    assert not later.fallen
    moved = turned = 0.0
    for o, before, after in zip(arr.objects, poses, later.poses):
        v = world_mesh(o).vertices
        v_after = (v - before[:3, 3]) @ before[:3, :3] @ after[:3, :3].T + after[:3, 3]  # the same points carried by the new pose
        moved = max(moved, float(np.linalg.norm(v_after - v, axis=1).max()))
        turned = max(turned, float(np.degrees(np.arccos(np.clip((np.trace(before[:3, :3].T @ after[:3, :3]) - 1) / 2, -1, 1)))))
    return moved, turned


def test_at_rest_one_second_later(heaps):
    """Every heap reported settled: simulated on for 1 s from its poses in a fresh world, every point moves <= 1 mm, every object turns <= 1 deg."""
    plan, arrs = heaps
    settled = {f: a for f, a in arrs.items() if a.report["settled"]}
    assert len(settled) >= 3 and any(a.report["restarts"] for a in settled.values())  # a rest that a restart undid, then one that held
    for frame, arr in settled.items():
        moved, turned = one_second_later(arr, plan.support, plan.spec)
        assert moved <= REST_M and turned <= REST_DEG, (frame, moved, turned)


def test_unsettled_heaps_named(heaps, bin_scene, asset_dir, cache_dir):
    """A heap whose rest a restart undid and that did not come to rest again is reported so, its moving objects named, and refused by default."""
    plan, arrs = heaps
    unsettled = {f: a for f, a in arrs.items() if not a.report["settled"]}
    assert unsettled
    refusing = load_placement(bin_table(), asset_dir / "config.toml", bin_scene[0], cache_dir=cache_dir)
    for frame, arr in unsettled.items():
        assert arr.report["restarts"] >= 1 and arr.report["moving"]
        assert set(arr.report["moving"]) <= {o.name for o in arr.objects}
        with pytest.raises(PlacementError, match=f"frame {frame}: .*still moving.*{arr.report['moving'][0]}"):
            place(refusing, 7, frame)


def test_same_seed_same_poses(dropped, bin_scene, asset_dir, cache_dir):
    plan, arr, _ = dropped
    again = place(load_placement(bin_table(), asset_dir / "config.toml", bin_scene[0], cache_dir=cache_dir), 7, 0)
    assert [o.name for o in again.objects] == [o.name for o in arr.objects]
    assert all(np.array_equal(a.pose, b.pose) and a.file == b.file and a.scale == b.scale for a, b in zip(arr.objects, again.objects))
    other = place(plan, 7, 1)  # negative control: another frame is another heap
    assert len(other.objects) != len(arr.objects) or not all(np.array_equal(a.pose, b.pose) for a, b in zip(arr.objects, other.objects))


def test_the_rest_window_is_the_configs(table_scene, asset_dir, cache_dir):
    """``rest_window_s`` is the window whose mean speeds start the restart check: a ball's rest is found only once a whole window lies after its landing.

    The check starts when the ball's centre moved less than 10 times
    ``rest_speed_mps`` times the window (1 mm for 0.1 s, 5 mm for 0.5 s)
    over the last window, so not before it came within that distance of
    where it lies plus one window (less a read, 20 ms, for the reads'
    grid); the check passes at once for a ball lying still, and the
    returned time is the check's start. A dead key (one fixed window) would
    find both rests at the same time.
    """
    table = {"method": "physics", "support": "table", "region": {"min": [-0.05, 0.9, -0.05], "max": [0.05, 1.0, 0.05]},
             "groups": [{"name": "ball", "assets": ["assets/sphere.ply"], "count": [1, 1]}]}
    found = {}
    for window_s in (0.1, 0.5):
        plan = load_placement({**table, "rest_window_s": window_s}, asset_dir / "config.toml", table_scene, cache_dir=cache_dir)
        arr = place(plan, 0, 0, record_period_s=plan.spec.time_step_s)
        assert arr.report["settled"]
        centre = np.array([at["ball/0"][:3, 3] for _, at in arr.trajectory])
        times = np.array([t for t, _ in arr.trajectory])
        near = np.linalg.norm(centre - centre[-1], axis=1) < 10 * plan.spec.rest_speed_mps * window_s
        came_s = times[np.flatnonzero(~near)[-1] + 1]  # from then on within the window's allowance of where it lies
        assert arr.report["time_s"] >= came_s + window_s - 0.02, (window_s, arr.report["time_s"], came_s)
        found[window_s] = arr.report["time_s"]
    assert found[0.5] > found[0.1] + 0.1, found


def test_the_fall_recorded(table_scene, asset_dir, cache_dir):
    """At 24 fps (10 steps of 1/240 s): samples at k/24 s from the start poses; a ball falls as g t^2 / 2 until it lands, then lies where place() says."""
    table = {"method": "physics", "support": "table", "region": {"min": [-0.05, 0.9, -0.05], "max": [0.05, 1.0, 0.05]},
             "groups": [{"name": "ball", "assets": ["assets/sphere.ply"], "count": [1, 1]}]}
    arr = place(load_placement(table, asset_dir / "config.toml", table_scene, cache_dir=cache_dir), 0, 0, record_period_s=1 / 24)
    times = [t for t, _ in arr.trajectory]
    assert times == [k * 10 / 240 for k in range(len(times))]  # the step's own time: k steps of exactly 1/240 s
    y = np.array([at["ball/0"][1, 3] for _, at in arr.trajectory])
    fall = y[0] - y[:3]
    # free fall for the first two samples (the ball starts >= 0.125 m above the table): Bullet's symplectic Euler
    # lands within one step's g dt t of g t^2 / 2
    t = np.array(times[:3])
    assert np.allclose(fall, 9.81 * t**2 / 2, rtol=0, atol=9.81 * t / 240 + 1e-12)
    assert times[-1] <= arr.report["time_s"] < times[-1] + 1 / 24  # recorded up to the end
    assert y[-1] == pytest.approx(0.75 + 0.025, abs=1e-3)  # resting on the top: its radius above it, within the contact's 1 mm


def test_a_box_from_the_table_top_rests_on_it(table_scene, asset_dir, cache_dir):
    """A region starting at the table top itself, 40 drops of one box: each ends on the top within Bullet's 1 mm margin, neither sunk nor hovering."""
    table = {"method": "physics", "support": "table", "region": {"min": [-0.2, 0.75, -0.2], "max": [0.2, 1.0, 0.2]},
             "groups": [{"name": "box", "assets": ["assets/box.ply"], "count": [1, 1]}]}
    plan = load_placement(table, asset_dir / "config.toml", table_scene, cache_dir=cache_dir)
    for frame in range(40):
        arr = place(plan, 0, frame)
        bottom = world_mesh(arr.objects[0]).bounds[0][1] - 0.75
        assert arr.report["settled"] and 0.0 <= bottom <= 1e-3, (frame, bottom)
