"""glTF assets rendered: geometry against an independent ray cast, an emissive texture against its texels.

(a) A glTF written by pygltflib with a nested node tree (a TRS root with a
non-uniform scale and a quaternion, a ``matrix`` child, a grandchild with a
negative determinant), placed twice in a scene. The test composes the node
matrices itself from the glTF spec's definitions (``T R S`` with the
quaternion through scipy, the column-major ``matrix``), places them with
scipy's extrinsic "xyz" Euler angles (the scene format's convention) and
casts the pixel-centre rays ``d = R^T K^-1 (u, v, 1)`` against those
triangles with trimesh's ray caster (``trimesh.ray.ray_triangle``, not our
code). The renderer's planar depth must match to 1e-4 relative (Mitsuba
intersects in float32, ~1e-7 relative; the acceptance criterion) at
pixels whose 3 x 3 neighbourhood hits one and the same part, and its
instance ids on >= 99.5 % of all pixels (edges are float32 coin tosses).
The normals show the winding: every rendered normal points out of the box
it belongs to (the mirrored node's triangles were flipped back). The
JSON's ``R_m2c``, ``t_m2c`` are the camera pose times the object's
placement to 1e-9 (float64 throughout).

(b) An emissive quad whose emissiveTexture has a KHR_texture_transform
(offset, rotation, scale), seen head-on: the radiance at pixel centres
away from texel edges is colour-science's sRGB decoding of the texel that
the spec's transform of the hit point's uv lands on, to 1 % (the
acceptance criterion; Mitsuba's sRGB table and float32 give ~1e-6), which
fixes the UV orientation (glTF's v down, (0, 0) the top-left texel),
the decoding and the transform's direction at once.
"""

from __future__ import annotations

import math

import colour
import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from render.api import load_config, render_frame
from tests.helpers import write
from tests.scene.gltf_builder import Builder, box, quad

W, H = 64, 48
CAMERA = {"width": W, "height": H, "fx": 75.0, "fy": 71.0, "cx": 31.2, "cy": 24.1,
          "position": [0.6, 1.4, 4.2], "look_at": [0.0, 0.1, 0.0], "up": [0.0, 1.0, 0.0]}
REL_TOL = 1e-4
ID_SHARE = 0.995

# the node tree, in the file's terms
ROOT_T, ROOT_Q, ROOT_S = [0.1, 0.2, -0.1], Rotation.from_euler("y", 25, degrees=True).as_quat(), [0.8, 0.5, 0.6]
CHILD_M = np.array([[0.0, -0.8, 0.0, 0.9], [0.8, 0.0, 0.0, 0.1], [0.0, 0.0, 0.8, 0.0], [0.0, 0.0, 0.0, 1.0]])  # turn 90 deg about z, scale 0.8
GRAND_T, GRAND_S = [1.2, 0.0, 0.0], [-0.7, 0.9, 0.8]  # a mirror: det < 0
PLACEMENTS = [("left", [-0.7, 0.0, 0.2], [10.0, -30.0, 5.0]), ("right", [0.8, -0.1, -0.4], [20.0, -40.0, 10.0])]


def trs(t, q, s) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = Rotation.from_quat(q).as_matrix() @ np.diag(s)
    m[:3, 3] = t
    return m


def placement(position, rotation_deg) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = Rotation.from_euler("xyz", rotation_deg, degrees=True).as_matrix()
    m[:3, 3] = position
    return m


@pytest.fixture(scope="module")
def nested(tmp_path_factory):
    """The rendered frame and the test's own world triangles: (frame, [(object id, part, triangles (M, 3, 3), box centre)])."""
    folder = tmp_path_factory.mktemp("nested")
    b = Builder()
    positions, faces = box()
    mesh = b.mesh(positions, faces)
    root = b.node(name="root", mesh=mesh, translation=ROOT_T, rotation=ROOT_Q.tolist(), scale=ROOT_S)
    child = b.node(parent=root, name="child", mesh=mesh, matrix=CHILD_M.T.ravel().tolist())  # glTF stores it column-major
    b.node(parent=child, name="mirrored", mesh=mesh, translation=GRAND_T, scale=GRAND_S)
    b.save(folder / "nested.glb")
    root_m = trs(ROOT_T, ROOT_Q, ROOT_S)
    nodes = [root_m, root_m @ CHILD_M, root_m @ CHILD_M @ trs(GRAND_T, [0, 0, 0, 1], GRAND_S)]
    assert np.linalg.det(nodes[2][:3, :3]) < 0
    objects = "\n".join(f'[[objects]]\nname = "{n}"\nshape = "asset"\nfile = "nested.glb"\nposition = {p}\nrotation_deg = {r}\n'
                        for n, p, r in PLACEMENTS)
    write(folder / "scene.toml", objects + '[[lights]]\ntype = "constant"\nradiance = [1.0, 1.0, 1.0]\n')
    frame = render_frame(load_config({"scene": {"file": str(folder / "scene.toml")}, "camera": CAMERA, "render": {"spp": 1}}))
    hom = np.c_[positions, np.ones(len(positions))]
    parts = []
    for iid, (_, p, r) in enumerate(PLACEMENTS, start=1):
        for k, node in enumerate(nodes):
            m = placement(p, r) @ node
            parts.append((iid, len(parts), (hom @ m.T)[:, :3][faces], m[:3, 3]))
    return frame, parts


def reference(frame, parts):
    """trimesh's nearest hits of the pixel-centre rays: planar depth (H, W) (inf: miss), object id and part index (H, W)."""
    K, R, t = (np.asarray(frame.metadata["camera"][k], float) for k in ("K", "R", "t"))
    u, v = np.meshgrid(np.arange(W, dtype=float), np.arange(H, dtype=float))
    d_c = np.linalg.solve(K, np.stack([u.ravel(), v.ravel(), np.ones(u.size)]))  # z = 1: the ray parameter is Z
    d_w = (R.T @ d_c).T
    centre = -R.T @ t
    tris = np.concatenate([tr for *_, tr, _ in parts])
    owner = np.concatenate([[(iid, k)] * len(tr) for iid, k, tr, _ in parts])
    mesh = trimesh.Trimesh(tris.reshape(-1, 3), np.arange(tris.size // 3).reshape(-1, 3), process=False)
    caster = trimesh.ray.ray_triangle.RayMeshIntersector(mesh)
    tri, ray, loc = caster.intersects_id(np.tile(centre, (u.size, 1)), d_w, multiple_hits=True, return_locations=True)
    z = np.full(u.size, np.inf)
    best = np.full(u.size, -1)
    depth = ((loc - centre) @ R.T)[:, 2]
    order = np.argsort(-depth)  # nearest written last
    z[ray[order]] = depth[order]
    best[ray[order]] = tri[order]
    ids = np.where(best >= 0, owner[np.maximum(best, 0), 0], 0)
    part = np.where(best >= 0, owner[np.maximum(best, 0), 1], -1)
    return z.reshape(H, W), ids.reshape(H, W), part.reshape(H, W)


def test_depth_and_ids_equal_an_independent_ray_cast(nested):
    frame, parts = nested
    z_ref, ids_ref, part = reference(frame, parts)
    gt = frame.ground_truth
    assert set(np.unique(ids_ref)) == {0, 1, 2}
    assert np.mean(gt["id"] == ids_ref) >= ID_SHARE
    pad = np.pad(part, 1, mode="edge")
    interior = np.all([pad[1 + dy:1 + dy + H, 1 + dx:1 + dx + W] == part for dy in (-1, 0, 1) for dx in (-1, 0, 1)], axis=0)
    inside = interior & (part >= 0)
    assert inside.sum() > 300  # the comparison has pixels of every part
    assert {p for p in np.unique(part[inside])} == set(range(len(parts)))
    np.testing.assert_allclose(gt["Z"][inside], z_ref[inside], rtol=REL_TOL)
    assert np.all(np.isinf(gt["Z"][interior & (part < 0)]))


def test_normals_point_out_of_every_box(nested):
    """Winding: the mirrored node's triangles face out as the others do (its winding was flipped back)."""
    frame, parts = nested
    _, _, part = reference(frame, parts)
    gt = frame.ground_truth
    for _, k, _, centre in parts:
        mask = part == k
        outward = np.einsum("ij,ij->i", gt["normal"][mask], gt["position"][mask] - centre)
        assert mask.sum() > 0 and np.all(outward > 0), k


def test_poses_are_the_composed_transform(nested):
    frame, _ = nested
    R, t = (np.asarray(frame.metadata["camera"][k], float) for k in ("R", "t"))
    for name, p, r in PLACEMENTS:
        entry = frame.metadata["objects"][name]
        m = placement(p, r)
        np.testing.assert_allclose(entry["R_m2c"], R @ m[:3, :3], atol=1e-9)
        np.testing.assert_allclose(entry["t_m2c"], R @ m[:3, 3] + t, atol=1e-9)
        assert entry["asset"]["units"] == "m" and len(entry["asset"]["sha256"]) == 64


# ---------------------------------------------------------------- (b) an emissive texture
TEXELS = np.array([[[255, 0, 0], [0, 255, 0], [0, 0, 255], [255, 255, 255]],
                   [[128, 64, 32], [10, 200, 90], [250, 128, 3], [60, 60, 60]],
                   [[0, 0, 0], [200, 200, 10], [33, 66, 99], [180, 20, 220]]], np.uint8)  # 3 rows x 4 columns
OFFSET, ROTATION, SCALE = [0.25, 0.1], 0.3, [1.4, 0.8]
TEXEL_MARGIN = 0.2  # pixels whose uv lies within this many texels of a texel edge are not compared


def khr_matrix(offset, rotation, scale) -> np.ndarray:
    """The extension's GLSL ``translation * rotation * scale``, its mat3 constructors read column by column."""
    translation = np.array([1, 0, 0, 0, 1, 0, offset[0], offset[1], 1], float).reshape(3, 3).T
    rot = np.array([math.cos(rotation), math.sin(rotation), 0, -math.sin(rotation), math.cos(rotation), 0, 0, 0, 1]).reshape(3, 3).T
    sc = np.array([scale[0], 0, 0, 0, scale[1], 0, 0, 0, 1], float).reshape(3, 3).T
    return translation @ rot @ sc


@pytest.mark.parametrize("texcoord", [0, 1])
def test_emissive_texture_reproduces_its_texels(texcoord, tmp_path):
    """With texcoord 1 the transform's texCoord picks TEXCOORD_1 (TEXCOORD_0 is a constant there: it would show one texel)."""
    b = Builder()
    tex = b.image(TEXELS, sampler={"magFilter": 9728, "minFilter": 9728, "wrapS": 10497, "wrapT": 10497})
    transform = {"offset": OFFSET, "rotation": ROTATION, "scale": SCALE, **({"texCoord": 1} if texcoord else {})}
    mat = b.material(emissiveFactor=[1.0, 1.0, 1.0], pbrMetallicRoughness={"baseColorFactor": [0.0, 0.0, 0.0, 1.0]},
                     emissiveTexture={"index": tex, "extensions": {"KHR_texture_transform": transform}})
    positions, faces, uv = quad(1.0)
    sets = {"TEXCOORD_0": np.zeros_like(uv), "TEXCOORD_1": uv} if texcoord else {"TEXCOORD_0": uv}
    b.node(name="quad", mesh=b.mesh(positions, faces, material=mat, **sets))
    b.g.extensionsUsed = ["KHR_texture_transform"]
    b.save(tmp_path / "quad.gltf", "external")
    write(tmp_path / "scene.toml", '[[objects]]\nname = "q"\nshape = "asset"\nfile = "quad.gltf"\n')
    camera = {"width": W, "height": H, "fx": 50.0, "position": [0.0, 0.0, 1.2], "look_at": [0.0, 0.0, 0.0]}
    frame = render_frame(load_config({"scene": {"file": str(tmp_path / "scene.toml")}, "camera": camera, "render": {"spp": 4}}))
    K, R, t = (np.asarray(frame.metadata["camera"][k], float) for k in ("K", "R", "t"))
    u, v = np.meshgrid(np.arange(W, dtype=float), np.arange(H, dtype=float))
    d = (R.T @ np.linalg.solve(K, np.stack([u.ravel(), v.ravel(), np.ones(u.size)]))).T
    c = -R.T @ t
    hit = c + d * (-c[2] / d[:, 2])[:, None]  # the plane z = 0
    on = (np.abs(hit[:, 0]) < 0.49) & (np.abs(hit[:, 1]) < 0.49)
    uv_hit = np.stack([hit[:, 0] + 0.5, 0.5 - hit[:, 1], np.ones(len(hit))])  # the quad's uv: (0, 0) at its top-left corner
    st = (khr_matrix(OFFSET, ROTATION, SCALE) @ uv_hit)[:2].T * [TEXELS.shape[1], TEXELS.shape[0]]  # texel units
    frac = st - np.floor(st)
    away = on & np.all((frac > TEXEL_MARGIN) & (frac < 1 - TEXEL_MARGIN), axis=1)
    col = np.floor(st[:, 0]).astype(int) % TEXELS.shape[1]
    row = np.floor(st[:, 1]).astype(int) % TEXELS.shape[0]
    expected = colour.cctf_decoding(TEXELS[row, col] / 255.0, function="sRGB")
    got = frame.radiance.reshape(-1, 3)
    assert away.sum() > 200
    assert len({(r, k) for r, k in zip(row[away], col[away])}) == TEXELS.shape[0] * TEXELS.shape[1]  # every texel seen
    np.testing.assert_allclose(got[away], expected[away], rtol=0.01, atol=0.01 * 0.05)
