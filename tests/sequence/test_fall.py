"""A ``[placement]`` in a ``[sequence]``: the physics fall itself rendered, checked against the simulation and a ray cast.

A box and a sphere (tests/placement/shapes.py, labelled) and a cylinder (a
distractor, ``label = false``) are dropped by PyBullet onto a table box
and watched from the side at 96 x 72 px, 24 fps, with a 30 ms exposure.
References, none of them the renderer: an independent re-run of the
placement (a fresh plan, a fresh PyBullet world: :func:`place` of frame 0,
recording every step), trimesh's pure-numpy ray caster
(``trimesh.ray.ray_triangle``) of the same meshes at the recorded poses
through the pixel centres of the OpenCV pinhole ``K``, and numpy projections
of the surface points carried by the recorded poses. Frame 5 (t = 0.208 s)
has both labelled objects in free fall at about 2 m/s.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation, Slerp

from render.placement.place import load_placement, place
from render.scene.description import Scene
from render.sequence.placed import PlacedObject
from render.sequence.plan import plan_sequence
from render.sequence.run import render_sequence_frame
from render.validation import read_toml
from tests.helpers import write
from tests.placement.shapes import COARSE, shapes

W, H, FX = 96, 72, 160.0
CAMERA = {"position": [0.0, 0.95, 0.9], "look_at": [0.0, 0.95, 0.0]}
FPS, FRAMES, EXPOSURE_S = 24.0, 8, 0.03
#: both labelled objects fall at about 2 m/s then, 0.8 to 1.0 m up, in view (and still 10 cm above the table at frame 6)
FRAME = 5
TABLE = {"name": "table", "shape": "box", "size": [1.2, 0.05, 0.9], "position": [0.0, 0.725, 0.0]}
FILES = {"box": "box", "ball": "sphere", "clutter": "cylinder"}


def _placement(method: str) -> str:
    """The ``[placement]`` table: a box and a sphere (labelled) and a cylinder (a distractor), one each."""
    groups = "".join(f'[[placement.groups]]\nname = "{g}"\nassets = ["{g}.ply"]\ncount = [1, 1]\n' + ("label = false\n" if g == "clutter" else "")
                     for g in FILES)
    region = "{ min = [-0.15, 1.1, -0.06], max = [0.15, 1.3, 0.06] }" if method == "physics" else "{ min = [-0.3, 0.75, -0.2], max = [0.3, 0.9, 0.2] }"
    decomposition = "[placement.decomposition]\n" + "".join(f"{k} = {v}\n" for k, v in COARSE.items()) if method == "physics" else ""
    return f'[placement]\nmethod = "{method}"\nsupport = "table"\nregion = {region}\n{decomposition}{groups}'


def _config(folder, method: str = "physics", in_scene: bool = False) -> object:
    """The sequence config in ``folder`` (its meshes and scene file too); ``in_scene``: its ``[placement]`` in the scene file."""
    for group, shape in FILES.items():
        shapes()[shape].export(folder / f"{group}.ply")
    write(folder / "scene.toml", '[[objects]]\nname = "table"\nshape = "box"\nsize = [1.2, 0.05, 0.9]\nposition = [0.0, 0.725, 0.0]\n'
          '[[lights]]\ntype = "constant"\nradiance = [1.0, 1.0, 1.0]\n' + (_placement(method) if in_scene else ""))
    return write(folder / f"{method}.toml", f'''seed = 0
[scene]
file = "scene.toml"
[camera]
width = {W}
height = {H}
fx = {FX}
position = {CAMERA["position"]}
look_at = {CAMERA["look_at"]}
[render]
spp = 8
[sensor]
exposure_s = {EXPOSURE_S}
[outputs]
flow = true
object_masks = true
[sequence]
fps = {FPS}
frames = {FRAMES}
''' + ("" if in_scene else _placement(method)))


@pytest.fixture(scope="module")
def fall(tmp_path_factory):
    """The plan, a fresh re-run of its placement, and frame FRAME rendered."""
    folder = tmp_path_factory.mktemp("fall")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("XDG_CACHE_HOME", str(folder / "cache"))  # CoACD's parts cached here, not in the user's cache
        config = _config(folder)
        plan = plan_sequence(config)
        table = read_toml(config)["placement"]
        fresh = place(load_placement(table, config, Scene.model_validate({"objects": [TABLE]})), 0, 0, record_period_s=1 / 240)
    return plan, fresh, render_sequence_frame(plan, FRAME)


def _recorded(fresh, name: str, time_s: float) -> np.ndarray:
    """The re-run's recorded pose (4, 4) at ``time_s``: positions linear, rotations slerped between its samples (scipy)."""
    times = np.array([t for t, _ in fresh.trajectory])
    poses = np.array([at[name] for _, at in fresh.trajectory])
    t = float(np.clip(time_s, times[0], times[-1]))  # before the drop and after the simulation: held
    m = np.eye(4)
    m[:3, 3] = [np.interp(t, times, poses[:, j, 3]) for j in range(3)]
    m[:3, :3] = Slerp(times, Rotation.from_matrix(poses[:, :3, :3]))(t).as_matrix()
    return m


def _K() -> np.ndarray:
    return np.array([[FX, 0.0, (W - 1) / 2], [0.0, FX, (H - 1) / 2], [0.0, 0.0, 1.0]])


def _world_meshes(fresh, time_s: float) -> dict:
    """Name -> trimesh of the table and every placed object at the re-run's pose at ``time_s`` (world, metres)."""
    table = trimesh.creation.box(extents=TABLE["size"], transform=trimesh.transformations.translation_matrix(TABLE["position"]))
    out = {"table": table}
    for o in fresh.objects:
        out[o.name] = shapes()[FILES[o.group]].copy().apply_transform(_recorded(fresh, o.name, time_s))
    return out


def _cast(meshes: dict, R: np.ndarray, t: np.ndarray, uv: np.ndarray):
    """First hit of the chief rays through pixel positions ``uv`` (N, 2): name (or ""), world point (N, 3), planar depth Z (N,)."""
    centre = -R.T @ t
    d = np.c_[uv, np.ones(len(uv))] @ np.linalg.inv(_K()).T @ R  # world directions whose camera z is 1
    names, points, Z = np.full(len(uv), "", dtype=object), np.full((len(uv), 3), np.nan), np.full(len(uv), np.inf)
    for name, mesh in meshes.items():
        caster = trimesh.ray.ray_triangle.RayMeshIntersector(mesh)
        where, rows, _ = caster.intersects_location(np.tile(centre, (len(uv), 1)), d, multiple_hits=True)
        for p, r in zip(where, rows):
            z = (R @ p + t)[2]
            if z < Z[r]:
                names[r], points[r], Z[r] = name, p, z
    return names, points, Z


def _pixels() -> np.ndarray:
    u, v = np.meshgrid(np.arange(W, dtype=float), np.arange(H, dtype=float))
    return np.c_[u.ravel(), v.ravel()]


def _pose(frame) -> tuple[np.ndarray, np.ndarray]:
    return np.asarray(frame.metadata["camera"]["R"]), np.asarray(frame.metadata["camera"]["t"])


def test_the_sequence_poses_its_objects_at_the_recorded_fall(fall):
    plan, fresh, frame = fall
    names = [p.name for p in plan.placed]
    assert names == ["box/0", "ball/0", "clutter/0"]  # labelled first, the distractor after them
    first = len(plan.frame(0)[1].scene.objects) - len(names) + 1
    times = np.array([t for t, _ in fresh.trajectory])
    for k in range(FRAMES):
        t_k = k / FPS
        j = int(np.argmin(np.abs(times - t_k)))
        assert abs(times[j] - t_k) < 1e-12  # 1/24 s is 10 steps of 1/240 s: frame k's instant is a recorded sample
        scene = plan.frame(k)[1].scene
        poses = plan.poses(k)
        for iid, name in enumerate(names, start=first):
            want = fresh.trajectory[j][1][name]
            # the engine's pose function at the middle of frame k's window, and the frame's scene description (its labels)
            np.testing.assert_allclose(poses[iid](plan.window_s / 2), want, atol=1e-9)
            np.testing.assert_allclose(scene.object(name).to_world(), want, atol=1e-9)
    # determinism: the plan's whole recorded fall is the independent re-run's, sample for sample
    for p in plan.placed:
        recorded = np.array([at[p.name] for _, at in fresh.trajectory])
        np.testing.assert_allclose(p.trajectory.times_s, times, atol=1e-12)
        np.testing.assert_allclose(p.trajectory.positions_m, recorded[:, :3, 3], atol=1e-9)
        np.testing.assert_allclose(p.trajectory.rotations, recorded[:, :3, :3], atol=1e-9)
        # after the simulation ends (everything at rest) the last pose is held
        np.testing.assert_allclose(p.trajectory.matrix(times[-1] + 10.0), recorded[-1], atol=1e-12)
    assert fresh.report["settled"] and not fresh.report["fallen"]
    assert frame.metadata["placement"] == fresh.report
    # the JSON's labels: the labelled objects only, posed in the camera as the recorded poses put them
    R, t = _pose(frame)
    objects = frame.metadata["objects"]
    assert "clutter/0" not in objects
    for name in ("box/0", "ball/0"):
        want = _recorded(fresh, name, FRAME / FPS)
        np.testing.assert_allclose(objects[name]["t_m2c"], R @ want[:3, 3] + t, atol=1e-9)
        np.testing.assert_allclose(objects[name]["R_m2c"], R @ want[:3, :3], atol=1e-9)


def test_masks_and_depth_are_a_ray_cast_at_the_recorded_poses(fall):
    plan, fresh, frame = fall
    R, t = _pose(frame)
    names, _, Z = _cast(_world_meshes(fresh, FRAME / FPS), R, t, _pixels())
    names, Z = names.reshape(H, W), Z.reshape(H, W)
    ids, depth = frame.ground_truth["id"], frame.ground_truth["Z"]
    by_name = {n: o["id"] for n, o in frame.metadata["objects"].items()}
    clutter = names == "clutter/0"
    assert clutter.sum() > 10 and np.all(ids[clutter] == 0)  # the distractor is seen, and is background in the mask
    for name in ("box/0", "ball/0"):
        ours, rendered = names == name, ids == by_name[name]
        # away from edges: pixels whose 3 x 3 neighbourhood in the cast is all one thing (a centre within float32
        # rounding of a silhouette may fall either way; a pose off by a pixel would still differ in a whole band)
        padded = np.pad(names, 1, mode="edge")
        flat = np.all([padded[1 + dy:H + 1 + dy, 1 + dx:W + 1 + dx] == names for dy in (-1, 0, 1) for dx in (-1, 0, 1)], axis=0)
        assert (ours & flat).sum() >= 20  # enough pixels to mean something
        iou = (ours & rendered & flat).sum() / ((ours | rendered) & flat).sum()
        assert iou >= 0.98, (name, iou)
        both = ours & rendered
        # planar depth of the same ray: float32 hit points about 1 m away, ~1e-7 m
        np.testing.assert_allclose(depth[both], Z[both], atol=1e-5)


def test_flow_is_the_surface_points_motion_under_the_recorded_poses(fall):
    plan, fresh, frame = fall
    R, t = _pose(frame)
    t_k, t_next = FRAME / FPS, (FRAME + 1) / FPS
    names, points, _ = _cast(_world_meshes(fresh, t_k), R, t, _pixels())
    flow = frame.ground_truth["flow_fw"].reshape(-1, 2)
    checked = 0
    for name in ("box/0", "ball/0"):
        rows = np.flatnonzero((names == name) & np.isfinite(flow[:, 0]))
        here, there = _recorded(fresh, name, t_k), _recorded(fresh, name, t_next)
        moved = (there @ np.linalg.inv(here) @ np.c_[points[rows], np.ones(len(rows))].T).T[:, :3]  # carried by the object
        X = moved @ R.T + t  # the camera stands still
        uv = X[:, :2] / X[:, 2:] @ _K()[:2, :2].T + _K()[:2, 2]
        want = uv - _pixels()[rows]
        assert len(rows) >= 20 and np.median(want[:, 1]) > 5.0  # the object falls several pixels between the frames
        # the renderer's surface point is float32 (~1e-7 m at 1 m, ~2e-5 px through fx = 160); its carry and projection float64
        np.testing.assert_allclose(flow[rows], want, atol=1e-3)
        checked += len(rows)
    assert checked >= 60


def test_motion_blur_spans_the_true_path_fallen_during_the_exposure(fall):
    plan, fresh, frame = fall
    R, t = _pose(frame)
    t_k = FRAME / FPS
    centre = R @ _recorded(fresh, "ball/0", t_k)[:3, 3] + t  # the sphere's centre (its mesh's origin) in the camera at t_k
    column = int(round(FX * centre[0] / centre[2] + (W - 1) / 2))
    # the reference: the column's silhouettes (every placed object) at t_k and their union over the exposure window
    # [t_k - D/2, t_k + D/2], 41 instants of the recorded path, rays every 0.05 px down the column
    v = np.arange(0.0, H - 1, 0.05)
    uv = np.c_[np.full(len(v), float(column)), v]

    def silhouettes(time_s):
        return _cast({n: m for n, m in _world_meshes(fresh, time_s).items() if n != "table"}, R, t, uv)[0] != ""

    now, covered = silhouettes(t_k), np.zeros(len(v), bool)
    for s in np.linspace(t_k - EXPOSURE_S / 2, t_k + EXPOSURE_S / 2, 41):
        covered |= silhouettes(s)
    # the fall during the exposure: the sphere's centre projected at the window's ends
    ends = [R @ _recorded(fresh, "ball/0", t_k + s * EXPOSURE_S / 2)[:3, 3] + t for s in (-1, 1)]
    fallen_px = FX * (ends[1][1] / ends[1][2] - ends[0][1] / ends[0][2])
    assert fallen_px > 8.0  # a blur long enough that a wrong path (or none) shows
    # the image: the background (the constant light seen directly) is 1 to float32 rounding; the streak darkens it
    table = np.flatnonzero(_cast({"table": _world_meshes(fresh, t_k)["table"]}, R, t, np.c_[np.full(H, float(column)), np.arange(H)])[0] != "")
    luminance = frame.radiance[: table.min() - 1, column].mean(-1)  # above the table's edge and the row whose box filter sees it
    seen = np.flatnonzero(luminance < 0.995)  # darker by 0.5 %: the sphere (radiance ~0.5) over 1 % of the pixel and exposure
    assert np.all(np.diff(seen) == 1)  # one streak
    # a box filter: row r sees the path where it crosses [r - 0.5, r + 0.5]; the end rows see it for a sliver of the
    # exposure (the streak's ends ramp over the 10 px fall), which may stay under the threshold: 1 px at each end
    top, bottom = v[covered].min(), v[covered].max()
    assert abs(seen.min() - round(top)) <= 1 and abs(seen.max() - round(bottom)) <= 1, (seen.min(), seen.max(), top, bottom)
    # so the streak is the still silhouette lengthened by the distance fallen: 1 px of quantisation at each end
    blur_px = (seen.max() - seen.min()) - (v[now].max() - v[now].min())
    assert abs(blur_px - fallen_px) <= 2.0, (blur_px, fallen_px)


def test_scattered_objects_stand_still_through_the_sequence(tmp_path):
    plan = plan_sequence(_config(tmp_path, "scatter"))
    assert [p.name for p in plan.placed] == ["box/0", "ball/0", "clutter/0"] and not plan.objects  # nothing moves
    assert all(isinstance(p, PlacedObject) and p.trajectory is None for p in plan.placed)
    first, last = plan.frame(0)[1].scene, plan.frame(FRAMES - 1)[1].scene
    for p in plan.placed:
        np.testing.assert_array_equal(first.object(p.name).to_world(), last.object(p.name).to_world())
        assert first.object(p.name).position[1] > 0.75  # on the table top


def test_a_scene_files_placement_is_placed_as_the_configs_own(tmp_path):
    own, in_scene = tmp_path / "own", tmp_path / "in_scene"
    own.mkdir(), in_scene.mkdir()
    want, got = plan_sequence(_config(own, "scatter")), plan_sequence(_config(in_scene, "scatter", in_scene=True))
    assert [p.name for p in got.placed] == [p.name for p in want.placed]
    for a, b in zip(got.placed, want.placed):  # the same draw from the same seed: the same poses, the files of its own folder
        assert (a.table["position"], a.table["rotation_deg"]) == (b.table["position"], b.table["rotation_deg"])
        assert a.table["file"] == str(in_scene / f"{a.name.split('/')[0]}.ply")
