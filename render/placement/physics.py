"""Physics placement: rigid bodies dropped onto a static support with PyBullet, simulated until at rest.

One PyBullet client per call, in DIRECT mode (no GUI, no threads), with a
fixed time step, a fixed number of solver iterations and deterministic
overlapping pairs: the same bodies and start poses give the same final poses
bit for bit, in any process. Each body collides as the convex parts of its
render mesh (:mod:`render.placement.decompose`); the support is static and
exact (a box as a box, a rectangle as a box whose top face it is, anything
else as its triangle mesh). Gravity is 9.81 m/s^2 along world -y.

Poses are 4x4 rigid maps from the body's own frame to the world. A body's
own frame is the asset frame (scaled); PyBullet's body frame sits at the
centre of mass, which :class:`Body` keeps the offset of.
"""

from __future__ import annotations

import contextlib
import os
import sys
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Optional

import numpy as np

from .meshes import Mesh

GRAVITY_MPS2 = 9.81
#: density of every body (water's): masses only matter relative to each other
DENSITY_KG_M3 = 1000.0
#: contact friction (Coulomb), rolling and spinning friction (m): wood on wood, and enough rolling
#: resistance that a ball or a can comes to rest on a level table within seconds
LATERAL_FRICTION = 0.5
ROLLING_FRICTION_M = 0.002
SPINNING_FRICTION_M = 0.002
#: thickness of the box a rectangle support is the top face of, metres
RECTANGLE_THICKNESS_M = 0.1
#: Bullet's collision margin of convex hulls and triangle meshes (PyBullet's default, 1 mm; measured: a hull box
#: rests 0.98 mm above a box, 1.98 mm above a triangle-mesh floor): a shell around the shape that contacts touch.
#: Each convex part is shrunk by half of it and a triangle-mesh support is inset by all of it (a box support has
#: its margin inside, Bullet's own way), so objects rest 0.5 mm from what they touch: taking back the whole margin
#: lets resting contacts sink the render meshes up to 0.7 mm into each other (measured over 7 heaps of 14-18
#: objects), half of it leaves 0.0 mm over the same heaps
MARGIN_M = 0.001
SHRINK_M = MARGIN_M / 2
INSET_M = MARGIN_M
#: how far inside its shrunk hull a part's collision hull may lie: the shrunk hull's vertices are thinned to a
#: subset whose hull is within this distance of every one of them (:func:`simplified`). Shrinking splits each
#: vertex of a CoACD part into a cluster (the shipped assets' parts: 150-830 vertices, 500-3100 once shrunk),
#: and Bullet's contact cost grows with the vertex count; thinned, the parts keep 10-170 (65 on average) and a
#: step of the bench's 20-asset drop costs about half (docs/placement.md "Cost"). A contact moves inwards by at
#: most this much, so objects rest 0.3-0.5 mm apart instead of 0.5 mm
SIMPLIFY_M = 0.0002
#: Bullet's contact breaking threshold (PyBullet's default 20 mm): shapes whose bounding boxes come closer than it
#: are tested pair by pair, and contact points are kept until they part by more. With the compound shapes of 4-22
#: parts, 5 mm cut a step of the bench's 20-asset drop by a further 20-30 % (docs/placement.md "Cost"). Measured over
#: 22 bin heaps: no render mesh inside another (0.0 mm, as at 20 mm); 2 mm let an object sink 3.8 mm into the floor
CONTACT_BREAKING_M = 0.005
#: how long a fresh world started at a rest is simulated to check it: the acceptance test's re-simulated second
#: (docs/placement.md "Physics"). Bullet's persistent manifolds gather contact points over steps and a restarted world
#: starts with those its first step finds (measured: 46 against 81 in a heap at rest, 61 after 12 steps), so a stack at rest in its
#: own world can slip when restarted (in 6 of 22 bin heaps, up to 1.92 mm); a shorter check misses slips that start
#: late (one heap's object stood still for 0.4 s of its restart, then slid)
RESTART_CHECK_S = 1.0
#: a restart check starts once every body's mean speeds over the last REST_WINDOW_S (the config's rest_window_s) are below
#: CHECK_START_FACTOR times the rest thresholds, and fails at the first read at which a body is past the check's
#: limit (the drop going on in the check's world): the check is the rest test. Measured side by side against a check
#: started after a rest window (0.5 s) at the thresholds and run to its end: 10 tabletop drops 1.19 s against 1.36 s
#: of CPU a frame, 22 bin heaps 0.77 s against 0.81 s, 18 against 17 settled, none moving over 1 mm / 1 deg in a
#: re-simulated second (docs/placement.md "Cost")
REST_WINDOW_S = 0.1
CHECK_START_FACTOR = 10.0


@dataclass(frozen=True, eq=False)
class Body:
    """A rigid body.

    Attributes
    ----------
    parts : tuple of ndarray, shape (K_i, 3)
        Vertices of each convex part in the body's own frame (metres, scale applied).
    """

    parts: tuple

    @property
    def com(self) -> np.ndarray:
        """Centre of mass (3,), own frame: the volume-weighted centroid of the parts' hulls."""
        return self._mass_properties[1]

    @property
    def mass_kg(self) -> float:
        return DENSITY_KG_M3 * self._mass_properties[0]

    @cached_property
    def _mass_properties(self) -> tuple[float, np.ndarray]:
        from scipy.spatial import ConvexHull

        vols, cens = [], []
        for p in self.parts:
            hull = ConvexHull(p)
            tri = p[hull.simplices]
            ref = p.mean(axis=0)
            v = np.abs(np.einsum("ij,ij->i", tri[:, 0] - ref, np.cross(tri[:, 1] - ref, tri[:, 2] - ref))) / 6.0
            vols.append(v.sum())
            cens.append((v[:, None] * (tri.sum(axis=1) + ref) / 4.0).sum(axis=0) / v.sum())
        vols = np.asarray(vols)
        return float(vols.sum()), (vols[:, None] * np.asarray(cens)).sum(axis=0) / vols.sum()

    @cached_property
    def collision_obj(self) -> str:
        """The shrunk and thinned parts (:func:`shrunk`, :func:`simplified`) about the centre of mass as OBJ text, one object per part.

        PyBullet makes it a compound of convex hulls. Made once per body:
        the hulls of a few thousand vertices cost more than a second's
        simulation.
        """
        from .decompose import parts_obj

        return parts_obj([simplified(shrunk(part)) - self.com for part in self.parts])

    @cached_property
    def extreme_points(self) -> np.ndarray:
        """The vertices of the convex hull of all its parts' vertices (K, 3), own frame: a rigid motion moves none of the parts' vertices farther than the farthest of these (a convex function's maximum over a polytope is at a vertex)."""
        from scipy.spatial import ConvexHull

        p = np.vstack(self.parts)
        return p[ConvexHull(p).vertices]

    def radius(self) -> float:
        """Radius of the sphere about the centre of mass holding every part, metres."""
        return float(max(np.linalg.norm(p - self.com, axis=1).max() for p in self.parts))


@dataclass(frozen=True, eq=False)
class Support:
    """The static body: a scene object's exact shape, world frame.

    Attributes
    ----------
    mesh : Mesh
        World-frame triangles (the exact render mesh).
    box_half_extents : ndarray, shape (3,), or None
        When the object is a box (or a rectangle: a box below its face):
        half its sides, metres, and ``box_pose`` places it.
    box_pose : ndarray, shape (4, 4), or None
        Rigid map from the box's centred frame to the world.
    """

    mesh: Mesh
    box_half_extents: Optional[np.ndarray] = None
    box_pose: Optional[np.ndarray] = None

    @cached_property
    def inset_vertices(self) -> np.ndarray:
        """The mesh's vertices as Bullet gets them: :func:`inset` by its margin (computed once)."""
        return inset(self.mesh)


@dataclass
class SimResult:
    """What a simulation ended with.

    Attributes
    ----------
    poses : list of ndarray, shape (4, 4)
        Own frame -> world of each body.
    settled : bool
        Every body moved and turned less than the rest thresholds allow over the rest window.
    time_s : float
        Simulated time.
    max_speed_mps, max_angular_speed_dps : float
        The largest mean speeds over the last window read, or over the
        last restart check (:func:`simulate`; there the speed of each
        body's farthest-moved vertex).
    moving : list of int
        Bodies above a threshold over the last rest window (empty when settled).
    fallen : list of int
        Bodies that fell off the support (below its lowest point): taken
        out of the simulation when they did, their poses are where they were then.
    trajectory : list of (float, list of ndarray)
        With ``record_period_s``: (time in seconds, every body's pose) from 0 on.
    restarts : int
        Restart checks that failed (:func:`simulate`): the simulation went
        on in the check's world.
    """

    poses: list
    settled: bool
    time_s: float
    max_speed_mps: float
    max_angular_speed_dps: float
    moving: list
    fallen: list
    trajectory: list = field(default_factory=list)
    restarts: int = 0


@contextlib.contextmanager
def _quiet():
    """Send the C library's stdout and stderr to /dev/null (PyBullet prints its build time and chats)."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = os.dup(1), os.dup(2)
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        os.dup2(null, 2)
        yield
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (null, *saved):
            os.close(fd)


def _pybullet():
    with _quiet():
        import pybullet
    return pybullet


def _quat(rotation: np.ndarray) -> list[float]:
    from scipy.spatial.transform import Rotation

    return [float(x) for x in Rotation.from_matrix(rotation).as_quat()]  # x, y, z, w as PyBullet's


def _matrix(quat) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_quat(np.asarray(quat, float)).as_matrix()


def _world(pb, time_step_s: float, solver_iterations: int, contact_breaking_m: float) -> int:
    with _quiet():
        client = pb.connect(pb.DIRECT)
    pb.setPhysicsEngineParameter(fixedTimeStep=time_step_s, numSolverIterations=solver_iterations, numSubSteps=0,
                                 deterministicOverlappingPairs=1, contactBreakingThreshold=contact_breaking_m, physicsClientId=client)
    pb.setGravity(0.0, -GRAVITY_MPS2, 0.0, physicsClientId=client)
    return client


def inset(mesh: Mesh, margin_m: float = INSET_M) -> np.ndarray:
    """``mesh``'s vertices moved so that each of its faces lies ``margin_m`` behind itself (against its normal), (N, 3).

    Bullet's triangle meshes have the margin too; each vertex moves by the
    least-squares ``d`` with ``n_f . d = -margin_m`` for the normals ``n_f`` of
    the faces around it: exact where at most three distinct planes meet (a
    box's corner), within the curvature elsewhere.
    """
    v, f = mesh.vertices, mesh.faces
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    length = np.linalg.norm(n, axis=1)
    keep = length > 1e-12 * max(1.0, float(np.abs(v).max())) ** 2
    n, f = n[keep] / length[keep, None], f[keep]
    out = v.copy()
    around: dict = {}
    for face, normal in zip(f.tolist(), n):
        for i in face:
            around.setdefault(i, []).append(normal)
    for i, normals in around.items():
        a = np.unique(np.round(np.asarray(normals), 9), axis=0)
        d = np.linalg.lstsq(a, np.full(len(a), -margin_m), rcond=None)[0]
        out[i] = v[i] + d
    return out


def _add_support(pb, client: int, support: Support) -> None:
    if support.box_half_extents is not None:
        shape = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[float(h) for h in support.box_half_extents], physicsClientId=client)
        pos, orn = support.box_pose[:3, 3], _quat(support.box_pose[:3, :3])
    else:
        shape = pb.createCollisionShape(pb.GEOM_MESH, vertices=support.inset_vertices.tolist(), indices=support.mesh.faces.ravel().tolist(),
                                        flags=pb.GEOM_FORCE_CONCAVE_TRIMESH, physicsClientId=client)
        pos, orn = np.zeros(3), [0.0, 0.0, 0.0, 1.0]
    uid = pb.createMultiBody(baseMass=0.0, baseCollisionShapeIndex=shape, basePosition=[float(x) for x in pos],
                             baseOrientation=orn, physicsClientId=client)
    pb.changeDynamics(uid, -1, lateralFriction=LATERAL_FRICTION, restitution=0.0, physicsClientId=client)


def shrunk(part: np.ndarray, margin_m: float = SHRINK_M) -> np.ndarray:
    """The vertices of the convex hull of ``part`` with every face moved ``margin_m`` inwards (K, 3).

    A part thinner than twice the margin is kept as it is (it has no inner hull).
    """
    from scipy.spatial import ConvexHull, HalfspaceIntersection, QhullError

    eq = ConvexHull(part).equations.copy()  # n . x + b <= 0 inside, n unit
    eq[:, 3] += margin_m
    inside = part.mean(axis=0)
    if not np.all(eq[:, :3] @ inside + eq[:, 3] < -1e-9):
        return part
    try:
        return HalfspaceIntersection(eq, inside).intersections
    except QhullError:
        return part


def hull_distance_m(points: np.ndarray, vertices: np.ndarray) -> float:
    """The largest distance from any of ``points`` (N, 3) to the convex hull of ``vertices`` (K, 3), metres (0 inside it).

    A point outside a convex polytope is closest to a point of a facet
    whose plane it lies above, so only those (point, facet) pairs are
    measured, the nearest facet of each point counting. A sliver facet
    (qhull's triangulation of coplanar points) has no closest point (NaN);
    a point above slivers only is bounded by its distance to the nearest
    vertex, never less than the true distance.
    """
    import trimesh
    from scipy.spatial import ConvexHull

    hull = ConvexHull(vertices)
    above = points @ hull.equations[:, :3].T + hull.equations[:, 3] > 0
    p, f = np.nonzero(above)
    if not len(p):
        return 0.0
    nearest = np.zeros(len(points))
    nearest[np.unique(p)] = np.inf
    with np.errstate(divide="ignore", invalid="ignore"):
        closest = trimesh.triangles.closest_point(vertices[hull.simplices[f]], points[p])
    np.fmin.at(nearest, p, np.linalg.norm(closest - points[p], axis=1))  # fmin: a NaN leaves the other facets' distance
    slivers = np.flatnonzero(np.isinf(nearest))  # every facet above the point a sliver
    nearest[slivers] = np.linalg.norm(points[slivers, None] - vertices[None], axis=2).min(axis=1, initial=np.inf)
    return float(nearest.max())


def simplified(points: np.ndarray, tolerance_m: float = SIMPLIFY_M) -> np.ndarray:
    """A subset of the vertices of ``points``' convex hull whose hull is within ``tolerance_m`` of every point (K, 3).

    Qhull's ``W`` option builds the hull from the points more than its
    distance above the hull so far; the result is checked
    (:func:`hull_distance_m`) and built again with half the distance until
    it holds (at distance 0 it is the whole hull). Being a subset, the
    hull lies inside ``points``' hull.
    """
    from scipy.spatial import ConvexHull

    above_m = tolerance_m
    while True:
        subset = points[ConvexHull(points, qhull_options=f"W{above_m!r}").vertices]
        if above_m < 1e-3 * tolerance_m or hull_distance_m(points, subset) <= tolerance_m:
            return subset
        above_m /= 2


def _obj_file(body: Body, folder: Path, index: int) -> Path:
    """``body``'s collision OBJ (:attr:`Body.collision_obj`) written into ``folder``: PyBullet reads compound shapes from files only."""
    path = folder / f"body{index}.obj"
    path.write_text(body.collision_obj)
    return path


def _add_body(pb, client: int, body: Body, pose: np.ndarray, shapes: dict, folder: Path) -> int:
    com = body.com
    key = id(body)
    if key not in shapes:  # one collision shape per distinct body (copies of an asset at one scale share it)
        shapes[key] = pb.createCollisionShape(pb.GEOM_MESH, fileName=str(_obj_file(body, folder, len(shapes))), physicsClientId=client)
    centre = pose[:3, :3] @ com + pose[:3, 3]  # PyBullet's body frame is at the centre of mass
    uid = pb.createMultiBody(baseMass=body.mass_kg, baseCollisionShapeIndex=shapes[key], basePosition=[float(x) for x in centre],
                             baseOrientation=_quat(pose[:3, :3]), physicsClientId=client)
    pb.changeDynamics(uid, -1, lateralFriction=LATERAL_FRICTION, rollingFriction=ROLLING_FRICTION_M, spinningFriction=SPINNING_FRICTION_M,
                      restitution=0.0, activationState=pb.ACTIVATION_STATE_DISABLE_SLEEPING, physicsClientId=client)
    return uid


class _World:
    """A fresh PyBullet client with the support and the bodies not yet fallen, at given poses and at rest.

    Built the same way every time (the same order of shapes and bodies),
    so two worlds from the same poses step bit for bit alike.
    """

    def __init__(self, pb, bodies: list[Body], poses: list[np.ndarray], support: Support, fallen: dict, time_step_s: float,
                 solver_iterations: int, contact_breaking_m: float):
        import tempfile

        self.pb, self.bodies, self.fallen, self.fallen_at_start = pb, bodies, fallen, set(fallen)
        self.client = _world(pb, time_step_s, solver_iterations, contact_breaking_m)
        _add_support(pb, self.client, support)
        shapes: dict = {}
        with tempfile.TemporaryDirectory(prefix="render-bullet-") as folder:  # PyBullet reads compound shapes from files only
            self.uids = {i: _add_body(pb, self.client, b, pose, shapes, Path(folder))
                         for i, (b, pose) in enumerate(zip(bodies, poses)) if i not in fallen}
        self.radii_m = np.array([b.radius() for b in bodies])
        self.floor = float(support.mesh.vertices[:, 1].min()) - self.radii_m

    def step(self) -> None:
        self.pb.stepSimulation(physicsClientId=self.client)

    def take_out_fallen(self) -> None:
        """Bodies whose centre is below the support's lowest point less their radius: their pose kept in ``fallen``, their body removed."""
        for i, uid in list(self.uids.items()):
            if self.pb.getBasePositionAndOrientation(uid, physicsClientId=self.client)[0][1] < self.floor[i]:
                self.fallen[i] = _pose(self.pb, self.client, uid, self.bodies[i])
                self.pb.removeBody(uid, physicsClientId=self.client)
                del self.uids[i]

    def poses(self) -> list[np.ndarray]:
        return [self.fallen[i] if i in self.fallen else _pose(self.pb, self.client, self.uids[i], b) for i, b in enumerate(self.bodies)]

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """Centres of mass (n, 3) and unit quaternions (n, 4) of the bodies (zeros for the fallen)."""
        c, q = np.zeros((len(self.bodies), 3)), np.tile([0.0, 0.0, 0.0, 1.0], (len(self.bodies), 1))
        for i, uid in self.uids.items():
            c[i], q[i] = self.pb.getBasePositionAndOrientation(uid, physicsClientId=self.client)
        return c, q

    def close(self) -> None:
        self.pb.disconnect(physicsClientId=self.client)


def simulate(bodies: list[Body], poses: list[np.ndarray], support: Support, duration_s: float, *, time_step_s: float = 1 / 240,
             solver_iterations: int = 50, rest_speed_mps: Optional[float] = None, rest_angular_speed_dps: float = 1.0,
             rest_window_s: float = REST_WINDOW_S, record_period_s: Optional[float] = None,
             contact_breaking_m: float = CONTACT_BREAKING_M, restart_check_s: float = RESTART_CHECK_S,
             check_start_factor: float = CHECK_START_FACTOR) -> SimResult:
    """Drop ``bodies`` from ``poses`` onto ``support`` and simulate.

    With a rest threshold, rest is decided by a restart: once every body
    is nearly at rest (its mean speeds over ``rest_window_s`` below
    ``check_start_factor`` times the thresholds), a fresh world is built
    at those poses (no velocities, no contacts kept from before) and
    simulated for ``restart_check_s``. If no vertex of any body's parts
    moved more than ``rest_speed_mps`` and no body turned more than
    ``rest_angular_speed_dps`` allow over that time, the bodies are at
    rest and the poses the check started from are returned (a restart
    from them was seen not to move them). The check fails at the first
    read (every 20 ms) at which a body is past that limit, and the
    simulation goes on in its world until the next near rest, checked
    again, up to ``duration_s``: the check is the rest test, and the
    fresh world is the drop's continuation.

    Parameters
    ----------
    bodies : list of Body
    poses : list of ndarray, shape (4, 4)
        Start poses, own frame -> world; start velocities are zero.
    support : Support
    duration_s : float
        The time limit for reaching rest (a restart check begun before it
        runs to its end), or the whole time without a rest threshold.
    time_step_s : float
        The fixed step.
    solver_iterations : int
    rest_speed_mps, rest_angular_speed_dps : float
        The rest thresholds (the distance a centre of mass moved, m/s; the
        angle a body turned, degrees/s); ``rest_speed_mps = None``: run the
        whole ``duration_s``.
    rest_window_s : float
        Seconds the mean speeds are taken over: below
        ``check_start_factor`` times the thresholds a restart check starts;
        without one (``restart_check_s = 0``), below the thresholds the
        bodies are at rest.
    record_period_s : float, optional
        Also keep every body's pose every ``record_period_s`` (rounded to
        whole steps; ``1 / fps`` of a sequence that shows the fall), from
        the start poses at time 0 up to the returned poses.
    contact_breaking_m : float
        Bullet's contact breaking threshold (metres): how far apart two
        shapes may be and still be tested and keep their contact points.
    restart_check_s : float
        Seconds of the restart check (above); 0: the first rest is final
        (as before the check, bench/rest.py's comparison).
    check_start_factor : float
        A restart check starts once the mean speeds over the last
        ``rest_window_s`` are below this many times the rest thresholds.

    Returns
    -------
    SimResult
    """
    pb = _pybullet()
    world = _World(pb, bodies, poses, support, {}, time_step_s, solver_iterations, contact_breaking_m)
    steps = int(round(duration_s / time_step_s))
    check_every = max(1, int(round(0.02 / time_step_s)))  # speeds read every 20 ms
    window = max(1, int(round(rest_window_s / time_step_s / check_every)))  # reads per window
    window_s = window * check_every * time_step_s
    check_steps = int(round(restart_check_s / time_step_s))
    record_every = max(1, int(round(record_period_s / time_step_s))) if record_period_s else 0
    trajectory = [(0.0, [p.copy() for p in poses])] if record_every else []
    step, restarts, settled = 0, 0, False
    history: list = []  # (centres, quaternions) at each check, the last window + 1 of them
    lin = ang = np.zeros(len(bodies))
    start_factor = check_start_factor if check_steps else 1.0
    points = [b.extreme_points for b in bodies]
    try:
        while step < steps:
            step = _advance(world, step, min(check_every, steps - step), record_every, time_step_s, trajectory)
            if rest_speed_mps is None:
                continue
            history = (history + [world.state()])[-(window + 1):]
            if len(history) <= window:
                continue
            lin, ang = _mean_speeds(history[0], history[-1], window_s)
            if not _at_rest(lin, ang, start_factor * rest_speed_mps, start_factor * rest_angular_speed_dps):
                continue
            if not check_steps:
                settled = True
                break
            at_rest, fallen_at_rest = world.poses(), dict(world.fallen)
            world.close()
            world = _World(pb, bodies, at_rest, support, fallen_at_rest, time_step_s, solver_iterations, contact_breaking_m)
            recorded = len(trajectory)
            held, after, lin, ang = _restart_check(world, points, at_rest, step, check_steps, check_every, record_every, time_step_s,
                                                   trajectory, rest_speed_mps, rest_angular_speed_dps)
            if held:
                settled = True
                del trajectory[recorded:]  # the returned poses are those the check started from, at ``step``
                break
            restarts += 1
            step, history = after, [world.state()]  # the next rest window is the check's world's own
        out = at_rest if settled and check_steps else world.poses()
        fallen = sorted(world.fallen)
    finally:
        world.close()
    moving = [] if settled else np.flatnonzero((lin >= rest_speed_mps) | (ang >= rest_angular_speed_dps)).tolist() if rest_speed_mps else []
    return SimResult(out, settled, step * time_step_s, float(lin.max(initial=0.0)), float(ang.max(initial=0.0)), moving, fallen,
                     trajectory, restarts)


def _advance(world: _World, step: int, count: int, record_every: int, time_step_s: float, trajectory: list) -> int:
    """``count`` steps of ``world`` from step number ``step``, the poses recorded every ``record_every`` steps (0: never); returns the step number reached."""
    for _ in range(count):
        world.step()
        step += 1
        if record_every and step % record_every == 0:
            trajectory.append((step * time_step_s, world.poses()))
    world.take_out_fallen()
    return step


def _restart_check(world: _World, points: list[np.ndarray], before: list[np.ndarray], step: int, check_steps: int, check_every: int,
                   record_every: int, time_step_s: float, trajectory: list, rest_speed_mps: float,
                   rest_angular_speed_dps: float) -> tuple[bool, int, np.ndarray, np.ndarray]:
    """Simulate the fresh ``world`` from the poses ``before`` for ``check_steps``, stopping at the first read (every ``check_every`` steps) at which a body is farther than the check allows.

    Returns whether it held, the step number reached and the speeds over
    the check (m/s, deg/s: displacement over the whole check's time). A
    failure is final the moment it is seen (a displacement already over the
    limit stays a failure of the whole check), so the rest of the check's
    time is the drop's own, in this world.
    """
    check_s = check_steps * time_step_s
    end = step + check_steps
    start = world.state()
    while step < end:
        step = _advance(world, step, min(check_every, end - step), record_every, time_step_s, trajectory)
        if step < end and _surely_still(start, world, rest_speed_mps * check_s, rest_angular_speed_dps * check_s):
            continue
        moved_m, turned_deg = _moves(points, before, world)
        lin, ang = moved_m / check_s, turned_deg / check_s
        if not _at_rest(lin, ang, rest_speed_mps, rest_angular_speed_dps):
            return False, step, lin, ang
    return True, step, lin, ang


def _surely_still(start, world: _World, limit_m: float, limit_deg: float) -> bool:
    """Whether no body can have moved a point ``limit_m`` or turned ``limit_deg`` since the state ``start``, by a bound from the centres and quaternions alone.

    A point ``r`` from the centre moves at most the centre's displacement
    plus ``2 sin(angle / 2) r``; the bound saves :func:`_moves`'s poses and
    vertices at most reads of a check (a tenth of a tabletop drop's CPU).
    """
    if world.fallen.keys() - world.fallen_at_start:
        return False
    c, q = world.state()
    angle = 2 * np.arccos(np.clip(np.abs(np.einsum("ij,ij->i", q, start[1])), 0.0, 1.0))
    bound_m = np.linalg.norm(c - start[0], axis=1) + 2 * np.sin(angle / 2) * world.radii_m
    return bool((bound_m < limit_m).all() and (np.degrees(angle) < limit_deg).all())


def _moves(points: list[np.ndarray], before: list[np.ndarray], world: _World) -> tuple[np.ndarray, np.ndarray]:
    """How far the farthest of each body's ``points`` (own frame) moved (m) and how far it turned (deg) from the poses ``before`` to ``world``'s (a fallen body: inf)."""
    moved, turned = np.zeros(len(points)), np.zeros(len(points))
    for i, uid in world.uids.items():
        a, b = before[i], _pose(world.pb, world.client, uid, world.bodies[i])
        p = points[i]
        moved[i] = np.linalg.norm(p @ (b[:3, :3] - a[:3, :3]).T + (b[:3, 3] - a[:3, 3]), axis=1).max()
        turned[i] = np.degrees(np.arccos(np.clip((np.trace(a[:3, :3].T @ b[:3, :3]) - 1) / 2, -1.0, 1.0)))
    for i in world.fallen.keys() - world.fallen_at_start:
        moved[i] = turned[i] = np.inf
    return moved, turned


def _at_rest(lin: np.ndarray, ang: np.ndarray, rest_speed_mps: float, rest_angular_speed_dps: float) -> bool:
    return bool((lin < rest_speed_mps).all() and (ang < rest_angular_speed_dps).all())


def _pose(pb, client: int, uid: int, body: Body) -> np.ndarray:
    """The body's own frame -> world (4, 4); PyBullet reports its centre of mass."""
    centre, quat = pb.getBasePositionAndOrientation(uid, physicsClientId=client)
    m = np.eye(4)
    m[:3, :3] = _matrix(quat)
    m[:3, 3] = np.asarray(centre) - m[:3, :3] @ body.com
    return m


def _mean_speeds(before, after, duration_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Mean linear (m/s) and angular (deg/s) speed of each body between two states ``duration_s`` apart.

    Over a window rather than at an instant: a body resting against a wall
    jitters at a few degrees per second for single steps without going anywhere.
    """
    lin = np.linalg.norm(after[0] - before[0], axis=1) / duration_s
    dot = np.clip(np.abs(np.einsum("ij,ij->i", after[1], before[1])), 0.0, 1.0)
    return lin, np.degrees(2 * np.arccos(dot)) / duration_s
