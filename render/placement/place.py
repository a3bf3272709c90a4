"""The front of placement: a ``[placement]`` table checked against its scene and files, then one arrangement per frame.

:func:`load_placement` validates the table, resolves each group's assets
(relative to the file that names them), reads every mesh, decomposes it
(physics; cached) and checks what spans the scene: the support exists, the
region lies above it, the counts can fit. :func:`place` draws a frame's
objects and poses from the frame's seed alone (``SeedSequence([seed,
frame])``, :meth:`render.seeds.FrameSeeds.vary_rng` of the key
``"placement"``), so any worker gets the same poses for the same frame, in
any order.
"""

from __future__ import annotations

import glob
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np
from pydantic import ValidationError

from ..errors import ConfigError
from ..seeds import FrameSeeds
from ..validation import validation_lines
from .config import Placement, PlacementError
from .decompose import convex_parts
from .meshes import Mesh, ray_down, read_mesh, support_mesh
from .physics import MARGIN_M, RECTANGLE_THICKNESS_M, Body, Support, simulate
from .rotations import random_rotation

#: the gap every start pose keeps from the region's bottom and from the other objects: two contact margins, as a
#: body that starts inside Bullet's margin of the support can stay sunk in it (a box 2.5 mm deep, rocking,
#: measured; started 2 mm higher it rests 0.49 mm above the top)
START_CLEARANCE_M = 2 * MARGIN_M
#: the densest random packing start poses may ask of the region: random sequential addition of
#: spheres jams at 38 % of the volume (Cooper 1988, Phys. Rev. A 38, 522), so 30 % keeps tries few
START_PACKING = 0.30


@dataclass(frozen=True, eq=False)
class Placed:
    """One placed object.

    Attributes
    ----------
    name : str
        ``"<group>/<k>"``, k = 0, 1, ... in the group's draw order.
    group : str
    file : pathlib.Path
        The asset file.
    units : {"m", "cm", "mm"}
    scale : float
        Uniform scale of the asset frame (metres) before the pose.
    pose : ndarray, shape (4, 4)
        Rigid map from the asset frame (metres, scaled) to the world.
    label : bool
        False: a distractor (id 0 in masks, no labels).
    """

    name: str
    group: str
    file: Path
    units: str
    scale: float
    pose: np.ndarray
    label: bool

    def to_world(self) -> np.ndarray:
        """4x4 asset frame (metres, unscaled) -> world: ``pose @ diag(scale)``."""
        m = self.pose.copy()
        m[:3, :3] *= self.scale
        return m

    def scene_object(self) -> dict:
        """The object as a scene file's ``[[objects]]`` table: ``shape = "asset"`` with this pose.

        ``rotation_deg`` is the scene format's (about x, then y, then z, fixed
        axes: ``R = Rz Ry Rx``), so :meth:`render.scene.description.Object.to_world`
        of the table is :meth:`to_world`.
        """
        from scipy.spatial.transform import Rotation

        angles = Rotation.from_matrix(self.pose[:3, :3]).as_euler("xyz", degrees=True)  # extrinsic x, y, z: Rz Ry Rx
        return {"name": self.name, "shape": "asset", "file": str(self.file), "units": self.units,
                "position": [float(x) for x in self.pose[:3, 3]], "rotation_deg": [float(a) for a in angles], "scale": float(self.scale)}


@dataclass
class Arrangement:
    """A frame's placed objects and what the placement reports about them.

    Attributes
    ----------
    objects : list of Placed
    report : dict
        ``method``; physics: ``settled``, ``time_s``, ``max_speed_mps``,
        ``max_angular_speed_dps``, ``moving`` and ``fallen`` (names),
        ``restarts`` (rests a restart undid,
        :func:`render.placement.physics.simulate`); the frame's JSON
        ``placement`` block.
    bodies : list of render.placement.physics.Body
        Physics: the rigid body of each object (to simulate on from the poses).
    trajectory : list of (float, dict)
        Physics with ``record_period_s``: (time in seconds from the drop,
        name -> pose (4, 4)) of the fall, the start poses first.
    """

    objects: list
    report: dict
    bodies: list = field(default_factory=list)
    trajectory: list = field(default_factory=list)


@dataclass
class _Asset:
    file: Path
    mesh: Mesh
    parts: Optional[list] = None  # convex parts (physics)


@dataclass
class PlacementPlan:
    """A checked ``[placement]`` ready to place frames: assets read, support built.

    Attributes
    ----------
    spec : Placement
    file : pathlib.Path
        The file the table came from (its error lines name it).
    prefix : str
        The table's dotted key (``"placement"``).
    assets : list of list of _Asset
        Per group, its files in sorted order.
    support : Support or None
    support_name : str or None
    """

    spec: Placement
    file: Path
    prefix: str
    assets: list
    support: Optional[Support]
    support_name: Optional[str] = None
    #: (group, asset, scale) -> Body of the frames placed so far, at most MAX_KEPT_BODIES: a body's mass
    #: properties and collision hulls cost more than its simulation's first second, and fixed scales repeat
    bodies: dict = field(default_factory=dict, repr=False, compare=False)

    def where(self, key: str) -> str:
        return f"{self.file}: {self.prefix}.{key}"


def _files(spec_assets, base: Path, where: str) -> list[Path]:
    if isinstance(spec_assets, str):
        pattern = spec_assets if Path(spec_assets).is_absolute() else str(base / spec_assets)
        found = sorted(Path(p).resolve() for p in glob.glob(pattern, recursive=True) if Path(p).is_file())
        if not found:
            raise ConfigError(f"{where}: matches no file ('{pattern}')")
        return found
    out = []
    for i, name in enumerate(spec_assets):
        p = Path(name) if Path(name).is_absolute() else base / name
        if not p.is_file():
            raise ConfigError(f"{where}[{i}]: no such file '{p}'")
        out.append(p.resolve())
    return out


def _support(scene, name: str, where: str) -> Support:
    try:
        obj = scene.object(name)
    except KeyError:
        names = ", ".join(repr(o.name) for o in scene.objects) or "none"
        raise ConfigError(f"{where}: no object named {name!r} in the scene (objects: {names})")
    mesh = support_mesh(obj, where)
    rigid = np.eye(4)
    rigid[:3, :3], rigid[:3, 3] = obj.rotation_at(0.0), obj.position
    s = obj.scale_vector()
    if obj.shape == "box":
        return Support(mesh, np.asarray(obj.size, float) * s / 2, rigid)
    if obj.shape == "rectangle":  # the top face of a box behind the rectangle's normal (local +z)
        w, h = obj.rectangle_size_m()
        below = np.eye(4)
        below[2, 3] = -RECTANGLE_THICKNESS_M / 2
        return Support(mesh, np.array([w / 2, h / 2, RECTANGLE_THICKNESS_M / 2]), rigid @ below)
    return Support(mesh)


def _check_region(plan: PlacementPlan) -> None:
    """The region lies above the support: the vertical through its centre meets the support below its bottom."""
    r = plan.spec.region
    lo, hi = np.asarray(r.min), np.asarray(r.max)
    centre = 0.5 * (lo + hi)
    top = max(hi[1], float(plan.support.mesh.vertices[:, 1].max())) + 1.0
    hit = ray_down(plan.support.mesh, np.array([centre[0], top, centre[2]]))
    name = plan.support_name
    if hit is None:
        raise ConfigError(f"{plan.where('region')}: does not lie above support {name!r}: the vertical through its centre "
                          f"(x = {centre[0]:g}, z = {centre[2]:g}) misses it")
    surface = hit[0]
    if plan.spec.method == "physics" and surface > lo[1] + 1e-9:  # 1 nm: the rounding of the support's transform
        raise ConfigError(f"{plan.where('region')}: does not lie above support {name!r}: its bottom (y = {lo[1]:g} m) is below "
                          f"the support's top surface there (y = {surface:g} m)")
    if plan.spec.method == "scatter" and not lo[1] - 1e-9 <= surface <= hi[1] + 1e-9:
        raise ConfigError(f"{plan.where('region')}: the support {name!r} is at y = {surface:g} m below the region's centre, "
                          f"outside its height range [{lo[1]:g}, {hi[1]:g}] m where objects may stand")


def _check_fit(plan: PlacementPlan) -> None:
    """Refuse counts that no draw can fit: even the group's smallest asset at its smallest scale, ``hi`` times."""
    r = plan.spec.region
    side = np.asarray(r.max) - np.asarray(r.min)
    need = 0.0
    for i, (group, assets) in enumerate(zip(plan.spec.groups, plan.assets)):
        s_lo = group.scale_range()[0]
        smallest = min(a.mesh.radius() for a in assets) * s_lo
        if plan.spec.method == "physics" and 2 * smallest > side.min():
            raise ConfigError(f"{plan.where(f'groups[{i}].assets')}: the smallest asset ({2 * smallest:.3g} m across at scale "
                              f"{s_lo:g}) does not fit the start region (its smallest side {side.min():.3g} m)")
        if plan.spec.method == "physics":
            need += group.count[1] * 4 / 3 * math.pi * smallest ** 3
    if need > START_PACKING * float(np.prod(side)):
        raise ConfigError(f"{plan.where('region')}: cannot hold the groups' largest counts: their bounding spheres fill "
                          f"{need / np.prod(side):.0%} of it, more than the {START_PACKING:.0%} random start poses can reach; "
                          "enlarge the region or lower the counts")


#: bodies kept across frames (:func:`_bodies`): a tabletop's assets at a few scales fit many times over
MAX_KEPT_BODIES = 256

#: the modules each method needs beyond the runtime install: the ``placement`` extra
#: (``pip install 'render[placement]'``; ``make test`` installs it), kept out because PyBullet weighs 100 MB
METHOD_MODULES = {"physics": ("pybullet", "coacd", "fcl"), "scatter": ("fcl",)}


def missing_modules(method: str) -> list[str]:
    """The modules ``method`` needs that are not installed (found without importing them)."""
    from importlib.util import find_spec

    return [m for m in METHOD_MODULES[method] if find_spec(m) is None]


def load_placement(table: dict, file: str | Path, scene, prefix: str = "placement", cache_dir: str | Path | None = None) -> PlacementPlan:
    """Validate a ``[placement]`` table and everything it names.

    Parameters
    ----------
    table : dict
        The parsed table.
    file : str or pathlib.Path
        The scene file or config it is in: relative asset names are relative
        to its folder, and error lines name it.
    scene : render.scene.description.Scene
        The scene the support is looked up in.
    prefix : str
        The table's dotted key in ``file``.
    cache_dir : str or pathlib.Path, optional
        The decomposition cache (:func:`render.placement.decompose.default_cache_dir`).

    Raises
    ------
    ConfigError
        One ``file: key: message`` line per problem; nothing is written but the cache.
    """
    file = Path(file)
    try:
        spec = Placement.model_validate(table)
    except ValidationError as e:
        raise ConfigError(validation_lines(file, e, prefix))
    missing = missing_modules(spec.method)
    if missing:
        raise ConfigError(f"{file}: {prefix}.method: {spec.method!r} needs the placement extra ({', '.join(missing)} not installed): "
                          "pip install -e '.[placement]' (make test installs it)")
    plan = PlacementPlan(spec, file, prefix, [], None, spec.support)
    for i, g in enumerate(spec.groups):
        where = plan.where(f"groups[{i}].assets")
        files = _files(g.assets, file.parent, where)
        if not g.repeat and g.count[1] > len(files):
            raise ConfigError(f"{plan.where(f'groups[{i}].count')}: {g.count[1]} objects without repeat need as many files; "
                              f"assets has {len(files)}")
        assets = []
        for k, f in enumerate(files):
            at = f"{where}[{k}]" if isinstance(g.assets, list) else where
            mesh = read_mesh(f, g.units, at)
            a = _Asset(f, mesh)
            if spec.method == "physics":
                a.parts = convex_parts(mesh, spec.decomposition, f"{at} ('{f.name}')", cache_dir)
            assets.append(a)
        plan.assets.append(assets)
    if spec.support is not None:
        plan.support = _support(scene, spec.support, plan.where("support"))
        _check_region(plan)
    _check_fit(plan)
    return plan


def _draw(plan: PlacementPlan, rng: np.random.Generator) -> list[tuple[int, int, float, str]]:
    """(group, asset, scale, name) of each object of the frame, group by group."""
    out = []
    for gi, (g, assets) in enumerate(zip(plan.spec.groups, plan.assets)):
        n = int(rng.integers(g.count[0], g.count[1] + 1))
        p = None if g.weights is None else np.asarray(g.weights) / np.sum(g.weights)
        picks = rng.choice(len(assets), size=n, replace=g.repeat, p=p)
        s_lo, s_hi = g.scale_range()
        scales = rng.uniform(s_lo, s_hi, size=n)
        out += [(gi, int(a), float(s), f"{g.name}/{k}") for k, (a, s) in enumerate(zip(picks, scales))]
    return out


def _lowest_free_y(x: float, z: float, r: float, y_lo: float, centres: list, radii: list) -> float:
    """The lowest height >= ``y_lo`` of a sphere of radius ``r`` at (x, z) that overlaps none of the placed spheres."""
    blocked = []
    for c, r2 in zip(centres, radii):
        d2 = (c[0] - x) ** 2 + (c[2] - z) ** 2
        if d2 < (r + r2) ** 2:
            h = np.sqrt((r + r2) ** 2 - d2)
            blocked.append((c[1] - h, c[1] + h))
    y = y_lo
    for lo, hi in sorted(blocked):  # up through the intervals that block the vertical at (x, z), lowest first
        if lo >= y:
            break  # free between y and the next interval
        y = max(y, hi)
    return y


def _start_poses(plan: PlacementPlan, bodies: list[Body], rng: np.random.Generator) -> list[np.ndarray]:
    """Random start poses inside the region whose bounding spheres (about the centres of mass) do not overlap.

    Each object gets a random rotation and a random point of the region's
    footprint, and the lowest height there at which its sphere is clear of
    those placed before it (a column filled from the bottom, so a tall
    region takes many objects), all of them ``START_CLEARANCE_M`` apart and
    above the region's bottom; a height above the region's top is tried again.
    """
    lo, hi = np.asarray(plan.spec.region.min), np.asarray(plan.spec.region.max)
    centres, radii, poses = [], [], []
    for k, body in enumerate(bodies):
        r = body.radius() + START_CLEARANCE_M / 2  # spheres this much larger keep the clearance between any two
        if not np.all(hi - lo > 2 * r):
            raise PlacementError(f"{plan.where('region')}: object {k} ({2 * r:.3g} m across) does not fit the start region")
        for _ in range(plan.spec.max_tries):
            rot = random_rotation(rng)
            x, z = rng.uniform(lo[[0, 2]] + r, hi[[0, 2]] - r)
            y = _lowest_free_y(x, z, r, lo[1] + r + START_CLEARANCE_M / 2, centres, radii)
            if y <= hi[1] - r:
                break
        else:
            raise PlacementError(f"{plan.where('region')}: cannot hold {len(bodies)} objects: no start pose without overlap "
                                 f"for object {k} after {plan.spec.max_tries} tries ({plan.prefix}.max_tries); enlarge the region or lower the counts")
        c = np.array([x, y, z])
        centres.append(c)
        radii.append(r)
        m = np.eye(4)
        m[:3, :3], m[:3, 3] = rot, c - rot @ body.com
        poses.append(m)
    return poses


def _bodies(plan: PlacementPlan, drawn: list) -> list[Body]:
    """The rigid body of each drawn object; copies of one asset at one scale share theirs (and so their collision shape).

    Bodies are kept in ``plan.bodies`` across frames (the oldest dropped
    beyond :data:`MAX_KEPT_BODIES`: scales drawn from a range never repeat);
    a kept body is the very data a new one would be, so frames do not
    depend on what was placed before them.
    """
    for g, a, s, _ in drawn:
        if (g, a, s) not in plan.bodies:
            plan.bodies[(g, a, s)] = Body(tuple(p * s for p in plan.assets[g][a].parts))
            while len(plan.bodies) > MAX_KEPT_BODIES:
                plan.bodies.pop(next(iter(plan.bodies)))
    return [plan.bodies[(g, a, s)] for g, a, s, _ in drawn]


def place(plan: PlacementPlan, seed: int, frame: int, record_period_s: Optional[float] = None) -> Arrangement:
    """The placed objects of one frame.

    Parameters
    ----------
    plan : PlacementPlan
    seed : int
        The config's root seed.
    frame : int
        The frame index.
    record_period_s : float, optional
        Physics: also record the fall, every object's pose every
        ``record_period_s`` seconds (``Arrangement.trajectory``).

    Raises
    ------
    PlacementError
        The region cannot hold the frame's objects, or (``unsettled =
        "refuse"``) objects still move at the time limit.
    """
    rng = FrameSeeds(seed, frame).vary_rng("placement")
    drawn = _draw(plan, rng)
    spec = plan.spec
    if spec.method == "scatter":
        from .scatter import scatter

        poses = scatter(plan, drawn, rng)
        report, bodies, trajectory = {"method": "scatter"}, [], []
    else:
        bodies = _bodies(plan, drawn)  # made per frame: scales drawn from a range never repeat, so a cache would only grow
        start = _start_poses(plan, bodies, rng)
        sim = simulate(bodies, start, plan.support, spec.settle_s, time_step_s=spec.time_step_s, solver_iterations=spec.solver_iterations,
                       rest_speed_mps=spec.rest_speed_mps, rest_angular_speed_dps=spec.rest_angular_speed_dps, rest_window_s=spec.rest_window_s,
                       record_period_s=record_period_s)
        poses = sim.poses
        moving = [drawn[i][3] for i in sim.moving]
        fallen = [drawn[i][3] for i in sim.fallen]
        report = {"method": "physics", "settled": sim.settled, "time_s": round(sim.time_s, 9), "max_speed_mps": sim.max_speed_mps,
                  "max_angular_speed_dps": sim.max_angular_speed_dps, "moving": moving, "fallen": fallen,
                  "restarts": sim.restarts}
        if spec.unsettled == "refuse" and fallen:
            raise PlacementError(f"{plan.where('region')}: frame {frame}: {len(fallen)} object(s) fell off the support {plan.support_name!r} "
                                 f"({', '.join(fallen)}): start them above its middle, or set {plan.prefix}.unsettled = \"render\" to leave them out")
        if spec.unsettled == "refuse" and not sim.settled:
            raise PlacementError(f"{plan.where('settle_s')}: frame {frame}: {len(moving)} object(s) still moving after {spec.settle_s:g} s "
                                 f"({', '.join(moving)}; up to {sim.max_speed_mps:.3g} m/s, {sim.max_angular_speed_dps:.3g} deg/s): "
                                 f"raise settle_s, or set {plan.prefix}.unsettled = \"render\"")
        kept = [i for i in range(len(drawn)) if i not in sim.fallen]
        drawn, poses, bodies = [drawn[i] for i in kept], [poses[i] for i in kept], [bodies[i] for i in kept]
        trajectory = [(t, {drawn[k][3]: at[i] for k, i in enumerate(kept)}) for t, at in sim.trajectory]
    objects = [Placed(name, plan.spec.groups[g].name, plan.assets[g][a].file, plan.spec.groups[g].units, s, pose, plan.spec.groups[g].label)
               for (g, a, s, name), pose in zip(drawn, poses)]
    return Arrangement(objects, report, bodies, trajectory)
