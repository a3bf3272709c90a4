"""Scatter placement: random poses whose exact render meshes touch nothing, tested with FCL.

On a support, each object stands on the surface met by a vertical line
through a random point of the region's footprint (a surface within the
region's height range), ``GAP_M`` above it along the surface normal;
``upright`` turns the asset's +y onto that normal and then about it only,
otherwise the rotation is uniform over SO(3). Without a support, each
object lies wholly inside the region (upright: turned about world +y only).
Every candidate is tested against the support's mesh and every object
placed before it (python-fcl's BVH of the exact triangles); after
``max_tries`` candidates for one object the frame is refused.
"""

from __future__ import annotations

import numpy as np

from .config import PlacementError
from .meshes import Mesh, ray_down
from .rotations import align_y, random_rotation, turn_y

#: clearance between a scattered object and the surface it stands on, metres: FCL reports
#: touching triangles as a collision, and 0.1 mm is far below what a camera resolves
GAP_M = 1e-4


def _bvh(mesh: Mesh):
    import fcl

    bvh = fcl.BVHModel()
    bvh.beginModel(len(mesh.vertices), len(mesh.faces))
    bvh.addSubModel(mesh.vertices, mesh.faces)
    bvh.endModel()
    return bvh


def _candidate(plan, mesh: Mesh, upright: bool, rng: np.random.Generator):
    """One random pose (4, 4) of ``mesh`` (its own frame, scaled), or None when the draw lands nowhere."""
    lo, hi = np.asarray(plan.spec.region.min), np.asarray(plan.spec.region.max)
    pose = np.eye(4)
    if plan.support is None:
        rot = turn_y(rng.uniform(0, 2 * np.pi)) if upright else random_rotation(rng)
        v = mesh.vertices @ rot.T
        vmin, vmax = v.min(axis=0), v.max(axis=0)
        room = (hi - lo) - (vmax - vmin)
        if np.any(room < 0):
            return None
        pose[:3, :3], pose[:3, 3] = rot, lo - vmin + rng.uniform(0, 1, size=3) * room
        return pose
    x, z = rng.uniform(lo[[0, 2]], hi[[0, 2]])
    angle = rng.uniform(0, 2 * np.pi)
    free = None if upright else random_rotation(rng)
    hit = ray_down(plan.support.mesh, np.array([x, hi[1], z]))
    if hit is None or hit[0] < lo[1]:
        return None
    y, n = hit
    rot = align_y(n) @ turn_y(angle) if upright else free
    v = mesh.vertices @ rot.T
    centre = 0.5 * (v.min(axis=0) + v.max(axis=0))
    lift = GAP_M - (v @ n).min()
    pose[:3, :3] = rot
    pose[:3, 3] = np.array([x, y, z]) + n * lift - (centre - n * (centre @ n))
    return pose


def scatter(plan, drawn: list, rng: np.random.Generator) -> list[np.ndarray]:
    """Collision-free poses (4, 4, asset frame scaled -> world) of the drawn objects, in their order.

    Parameters
    ----------
    plan : render.placement.place.PlacementPlan
    drawn : list of (group, asset, scale, name)
    rng : numpy.random.Generator

    Raises
    ------
    render.placement.config.PlacementError
        An object found no free pose in ``max_tries`` candidates.
    """
    import fcl

    manager = fcl.DynamicAABBTreeCollisionManager()
    keep = []  # the managed objects must outlive the manager's use of them
    if plan.support is not None:
        keep.append(fcl.CollisionObject(_bvh(plan.support.mesh), fcl.Transform()))
        manager.registerObject(keep[-1])
    manager.setup()
    poses = []
    for g, a, s, name in drawn:
        mesh = plan.assets[g][a].mesh.scaled(s)
        bvh = _bvh(mesh)
        for _ in range(plan.spec.max_tries):
            pose = _candidate(plan, mesh, plan.spec.groups[g].upright, rng)
            if pose is None:
                continue
            obj = fcl.CollisionObject(bvh, fcl.Transform(pose[:3, :3], pose[:3, 3]))
            data = fcl.CollisionData(request=fcl.CollisionRequest())
            manager.collide(obj, data, fcl.defaultCollisionCallback)
            if not data.result.is_collision:
                keep.append(obj)
                manager.registerObject(obj)
                manager.update()
                poses.append(pose)
                break
        else:
            raise PlacementError(f"{plan.where('region')}: cannot hold {len(drawn)} objects: no free pose for {name} after "
                                 f"{plan.spec.max_tries} tries ({plan.prefix}.max_tries); enlarge the region or lower the counts")
    return poses
