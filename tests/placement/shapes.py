"""Test meshes written as files (trimesh primitives and two non-convex solids, a torus and an L-shaped prism), a bin, and the checks on placed meshes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

#: CoACD settings coarse enough for a test (a torus decomposes in ~2 s, not ~8 s)
COARSE = {"threshold": 0.1, "resolution": 1000, "mcts_iterations": 60, "mcts_nodes": 10, "mcts_max_depth": 2}


def l_prism(arm_m: float = 0.1, width_m: float = 0.03, depth_m: float = 0.03) -> trimesh.Trimesh:
    """A closed L-shaped prism: the L in the xy plane, extruded along z, outward faces."""
    a, w = arm_m, width_m
    poly = np.array([[0, 0], [a, 0], [a, w], [w, w], [w, a], [0, a]], float)
    n = len(poly)
    v = np.vstack([np.c_[poly, np.zeros(n)], np.c_[poly, np.full(n, depth_m)]])
    fan = [(0, k, k + 1) for k in range(1, n - 1)]  # vertex 0 sees every other vertex of the L
    faces = [(i, k, j) for i, j, k in fan] + [(i + n, j + n, k + n) for i, j, k in fan]
    for k in range(n):
        k1 = (k + 1) % n
        faces += [(k, k1, k1 + n), (k, k1 + n, k + n)]
    m = trimesh.Trimesh(v - [a / 3, a / 3, depth_m / 2], np.array(faces), process=True)
    trimesh.repair.fix_normals(m)
    return m


def shapes() -> dict[str, trimesh.Trimesh]:
    """Name -> mesh, a few centimetres each, metres."""
    return {
        "box": trimesh.creation.box(extents=[0.06, 0.04, 0.03]),
        "sphere": trimesh.creation.icosphere(subdivisions=2, radius=0.025),
        "cylinder": trimesh.creation.cylinder(radius=0.02, height=0.07, sections=24),
        "capsule": trimesh.creation.capsule(height=0.05, radius=0.015, count=[12, 12]),
        "torus": trimesh.creation.torus(0.04, 0.012, major_sections=24, minor_sections=12),
        "ell": l_prism(),
    }


def write_shapes(folder: Path) -> dict[str, Path]:
    """Write each shape as ``<folder>/<name>.ply``; name -> file."""
    folder.mkdir(parents=True, exist_ok=True)
    out = {}
    for name, mesh in shapes().items():
        out[name] = folder / f"{name}.ply"
        mesh.export(out[name])
    return out


def bin_walls(inner_m: float = 0.24, wall_m: float = 0.03, height_m: float = 0.15, floor_y_m: float = 0.0) -> list[trimesh.Trimesh]:
    """An open box (a bin) as five boxes: the floor (its top face at ``floor_y_m``) and four walls, world frame, metres."""
    half, t = inner_m / 2, wall_m
    outer = inner_m + 2 * t

    def box(extents, centre):
        return trimesh.creation.box(extents=extents, transform=trimesh.transformations.translation_matrix(centre))

    y = floor_y_m
    return [
        box([outer, t, outer], [0, y - t / 2, 0]),
        box([t, height_m, outer], [-half - t / 2, y + height_m / 2, 0]),
        box([t, height_m, outer], [half + t / 2, y + height_m / 2, 0]),
        box([inner_m, height_m, t], [0, y + height_m / 2, -half - t / 2]),
        box([inner_m, height_m, t], [0, y + height_m / 2, half + t / 2]),
    ]


def world_mesh(placed) -> trimesh.Trimesh:
    """A placed object's render mesh in the world, read from its file by trimesh (not by the placement code)."""
    m = trimesh.load(placed.file, force="mesh", process=False)
    m.apply_transform(placed.to_world())
    return m


def penetration_m(a: trimesh.Trimesh, b: trimesh.Trimesh, samples: int = 1500, seed: int = 0) -> float:
    """How deep ``a``'s surface reaches inside the closed mesh ``b``, metres (0 when it does not).

    trimesh's signed distance (positive inside ``b``) at ``a``'s vertices and
    ``samples`` random points of its surface; only points near ``b``'s bounds are queried.
    """
    pts = np.vstack([a.vertices, trimesh.sample.sample_surface(a, samples, seed=seed)[0]])
    lo, hi = b.bounds
    near = np.all((pts > lo - 1e-3) & (pts < hi + 1e-3), axis=1)
    if not near.any():
        return 0.0
    return max(0.0, float(trimesh.proximity.signed_distance(b, pts[near]).max()))
