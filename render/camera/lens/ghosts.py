"""Ghost images of a lens: light reflected twice inside it, by surface pair.

A *ghost path* of the surface pair ``(i, j)``, ``i < j``: the ray from the
object transmits through surfaces ``0 .. j-1``, reflects at ``j`` back
towards the object, transmits through ``j-1 .. i+1``, reflects at ``i``
towards the image again and transmits through ``i+1 .. last`` to the sensor.
Every pair of reflecting surfaces (those with Fresnel films,
:func:`~render.camera.lens.coatings.surface_films`) has one; more than two
reflections carry at most ``R^4`` (``< 1e-5`` of the light for bare glass)
and are left out. The *direct path* (no reflection) is the lens's image.

Two analyses, both at one wavelength:

* **Paraxial** (:func:`paraxial_ghost`): the y-nu trace of the unfolded path
  with signed indices (a reflection turns ``n`` into ``-n``: ``n' u' = n u -
  y c (n' - n)`` with ``n' = -n``, Welford, *Aberrations of Optical Systems*,
  §2), as a 2 x 2 matrix from the ray ``(y, u)`` on the first vertex plane
  to the sensor: where the ghost of a distant point focuses, where its
  centre lands for a field angle, how large its disk is, and its energy at
  normal incidence (the two reflectances times the transmissions).
* **Real rays** (:func:`trace_path`): the same path with the real surfaces,
  clear apertures and the Fresnel reflectance or transmittance of each
  surface at the ray's own angle (:mod:`render.camera.lens.fresnel`).
  Written for numpy and Dr.Jit alike, like :mod:`render.camera.lens.trace`:
  the render kernel's ghost pass (:mod:`render.engine.ghosts`) runs it.

Rays of a point source are sampled on the first vertex plane (``z = 0``)
inside the box that holds every ray that gets through the path
(:func:`beam_box`, found by a coarse grid of rays); a ray through a point
of that plane carries the power ``I dA cos(theta) / r^2`` of the solid angle
it stands for.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..arith import NUMPY, Arith
from .fresnel import reflectance, transmittance
from .trace import _dot, intersect, refract

#: pairs whose two normal-incidence reflectances multiply to less than this are left out (a fraction of the light)
MIN_PAIR_REFLECTANCE = 1e-7
#: rays across the coarse grid that finds a path's beam on the first vertex plane
BOX_GRID = 64
#: times the search for a beam doubles when the beam reaches its edge
BOX_WIDENINGS = 4


@dataclass(frozen=True)
class Step:
    """One surface of a path: its index, the direction of travel (+1 towards the image), and whether the ray reflects there."""

    surface: int
    direction: int
    reflect: bool = False


def reflecting_surfaces(films: Sequence) -> list[int]:
    """The surfaces that reflect (films not ``None``: every refracting surface with Fresnel on)."""
    return [k for k, f in enumerate(films) if f is not None]


def ghost_pairs(films: Sequence) -> list[tuple[int, int]]:
    """Every pair ``(i, j)``, ``i < j``, of reflecting surfaces: the ghost paths of the lens."""
    surfaces = reflecting_surfaces(films)
    return [(i, j) for a, i in enumerate(surfaces) for j in surfaces[a + 1:]]


def pair_reflectance(system, films, pair, wavelength_nm: float | None = None) -> float:
    """The product of the pair's two reflectances at normal incidence (default at the d line)."""
    from .system import D_LINE_NM

    wl = D_LINE_NM if wavelength_nm is None else float(wavelength_nm)
    indices = system.indices(wl)
    out = 1.0
    for step in path_steps(len(system.surfaces), pair):
        if step.reflect:
            n1, n2, layers = sides(step, indices, films)
            out *= float(reflectance(1.0, n1, n2, layers or (), wl)[2])
    return out


def active_pairs(system, films) -> list[tuple[int, int]]:
    """The pairs worth tracing: those whose :func:`pair_reflectance` is at least :data:`MIN_PAIR_REFLECTANCE`."""
    return [pair for pair in ghost_pairs(films) if pair_reflectance(system, films, pair) >= MIN_PAIR_REFLECTANCE]


def path_steps(n_surfaces: int, pair: tuple[int, int] | None) -> list[Step]:
    """The surfaces a path meets in order; ``pair`` ``None`` is the direct path (the lens's image)."""
    if pair is None:
        return [Step(k, +1) for k in range(n_surfaces)]
    i, j = pair
    if not 0 <= i < j < n_surfaces:
        raise ValueError(f"a ghost pair is two surfaces i < j of the lens's {n_surfaces} (got {pair})")
    return ([Step(k, +1) for k in range(j)] + [Step(j, +1, True)] + [Step(k, -1) for k in range(j - 1, i, -1)]
            + [Step(i, -1, True)] + [Step(k, +1) for k in range(i + 1, n_surfaces)])


def sides(step: Step, indices, films):
    """Indices before and after the surface in the order the light meets them, and the films in that order."""
    k = step.surface
    if step.direction > 0:
        return indices[k], indices[k + 1], films[k]
    layers = films[k]
    return indices[k + 1], indices[k], None if layers is None else tuple(reversed(layers))


def _reflect(d, normal):
    c = _dot(d, normal)
    return tuple(d[a] - 2.0 * c * normal[a] for a in range(3))


def trace_path(p, d, steps: Sequence[Step], surfaces, indices, refracting, films, wavelengths_nm=(550.0,), xp: Arith = NUMPY,
               record: list | None = None):
    """Real rays along a path, with the Fresnel factor of every surface met.

    Parameters
    ----------
    p, d : tuple of 3 arrays
        Start points (in object space, before the first surface) and unit directions (lens coordinates, mm).
    steps : sequence of Step
        :func:`path_steps`.
    surfaces : sequence of TraceSurface
    indices : sequence
        ``len(surfaces) + 1`` indices (air first) at the rays' wavelength.
    refracting : sequence of bool
    films : sequence
        Per surface ``None`` (no reflection, transmits 1) or its films in
        object-to-image order (:func:`~render.camera.lens.coatings.surface_films`).
    wavelengths_nm : sequence of float
        The films' phase (one weight per wavelength: the RGB channels of a coated lens).
    xp : Arith
    record : list, optional
        Receives the hit point of every surface met, in order (drawings).

    Returns
    -------
    p, d : tuple of 3 arrays
        After the last surface.
    ok : bool array
        Met every surface inside its clear aperture, no total internal reflection.
    weights : list of arrays
        Per wavelength, the product of the reflectances at the two reflections
        and the transmittances at the other surfaces crossed.
    """
    ok = True
    weights = [1.0] * len(wavelengths_nm)
    for step in steps:
        p, normal, hit = intersect(surfaces[step.surface], p, d, xp)
        ok = ok & hit
        if record is not None:
            record.append(p)
        n1, n2, layers = sides(step, indices, films)
        cos_i = _dot(normal, d)
        cos_i = xp.select(cos_i < 0.0, -cos_i, cos_i)
        if step.reflect:
            d = _reflect(d, normal)
            weights = [w * reflectance(cos_i, n1, n2, layers or (), wl, xp)[2] for w, wl in zip(weights, wavelengths_nm)]
        elif refracting[step.surface]:
            d, through = refract(d, normal, n1, n2, xp)
            ok = ok & through
            if layers is not None:
                weights = [w * transmittance(cos_i, n1, n2, layers, wl, xp) for w, wl in zip(weights, wavelengths_nm)]
    return p, d, ok, weights


def to_plane(p, d, z_mm):
    """Where rays meet the plane ``z = z_mm`` (x, y), and whether they reach it going forward."""
    t = (z_mm - p[2]) / d[2]
    return p[0] + t * d[0], p[1] + t * d[1], d[2] > 0.0


def lens_point(camera, world) -> tuple[float, float, float]:
    """Lens coordinates (mm) of a world point (m) seen by a ``model = "lens"`` camera.

    The camera frame (OpenCV, ``X_c = R X_w + t``, metres, origin at the
    entrance pupil) to the lens's: ``(x, -y, z_EP - z)`` in millimetres.
    """
    c = np.asarray(camera.R, float) @ np.asarray(world, float) + np.asarray(camera.t, float).ravel()
    return float(c[0] * 1e3), float(-c[1] * 1e3), float(camera.lens_system.entrance_pupil_z_mm - c[2] * 1e3)


def start_plane_mm(system) -> float:
    """A plane in front of the first surface (``z``, mm) where rays from a source start: 1 mm before its most forward point.

    Starting the rays there rather than at a distant source keeps the
    surface intersections exact in float32 (the kernel's precision).
    """
    s = system.prescription.surfaces[0]
    r = np.linspace(0.0, s.semi_diameter_mm, 65)
    c = s.curvature_per_mm
    sag = c * r * r / (1.0 + np.sqrt(np.maximum(1.0 - (1.0 + s.conic) * c * c * r * r, 0.0)))
    for k, a in enumerate(s.aspheric):
        sag = sag + a * r ** (2 * k + 2)
    return float(min(sag.min(), 0.0) - 1.0)


def source_rays(light_mm, qx, qy, z_start_mm: float, xp: Arith = NUMPY):
    """Rays from a point source towards points ``(qx, qy)`` of the first vertex plane, and the solid angle factor.

    Parameters
    ----------
    light_mm : tuple of 3
        The source (lens coordinates, mm).
    qx, qy : arrays
        Points of the plane ``z = 0``.
    z_start_mm : float
        :func:`start_plane_mm`: the rays start where they cross it.
    xp : Arith

    Returns
    -------
    p, d : tuple of 3 arrays
        Start points and unit directions.
    solid_angle_per_area : array
        ``cos(theta) / r^2`` (per mm^2 of the plane): a ray standing for
        ``dA`` of the plane carries the source's intensity times ``dA`` times it.
    """
    lx, ly, lz = light_mm
    dx, dy, dz = qx - lx, qy - ly, 0.0 * qx - lz
    r2 = dx * dx + dy * dy + dz * dz
    inv = 1.0 / xp.sqrt(r2)
    d = (dx * inv, dy * inv, dz * inv)
    back = -z_start_mm / d[2]
    return (qx - back * d[0], qy - back * d[1], 0.0 * qx + z_start_mm), d, (dz * inv) / r2


def beam_box(system, films, light_mm, pair, indices=None, grid: int = BOX_GRID):
    """The box ``(x0, x1, y0, y1)`` on the first vertex plane holding the rays of a point source that get through a path.

    The search starts from the paraxial beam (:func:`paraxial_beam_box`,
    widened by a quarter and 0.2 mm each way; the first surface's whole
    clear aperture when the paraxial beam is empty): a ``grid`` x ``grid``
    set of rays over it is traced, and the box of those that reach the
    sensor, padded by one cell each way (a convex beam reaches at most one
    cell beyond the grid points inside it), is the answer unless they touch
    the search's edge: then the search doubles about its centre and runs
    again (at most :data:`BOX_WIDENINGS` times), so that no part of the beam
    is left outside. ``None`` when no ray gets through.
    """
    indices = system.indices() if indices is None else indices
    first = system.surfaces[0]
    lx, ly, lz = (float(v) for v in light_mm)
    tan = math.hypot(lx, ly) / max(-lz, 1e-9)
    sag = abs(first.curvature_per_mm) * first.semi_diameter_mm ** 2  # at least the sphere's sag at the rim
    reach = first.semi_diameter_mm + sag * tan + 1e-3
    whole = (-reach, reach, -reach, reach)
    guess = paraxial_beam_box(system, pair, light_mm)
    if guess is None:
        region = whole
    else:
        x0, x1, y0, y1 = guess
        mx, my = 0.25 * (x1 - x0) + 0.2, 0.25 * (y1 - y0) + 0.2
        region = (x0 - mx, x1 + mx, y0 - my, y1 + my)
    g = (np.arange(grid) + 0.5) / grid
    for _ in range(BOX_WIDENINGS + 1):
        x0, x1, y0, y1 = region
        X, Y = np.meshgrid(x0 + (x1 - x0) * g, y0 + (y1 - y0) * g, indexing="ij")
        ok = _reaches(system, films, light_mm, pair, X.ravel(), Y.ravel(), indices).reshape(X.shape)
        if not ok.any():
            if region == whole:
                return None
            region = whole
            continue
        cx, cy = (x1 - x0) / grid, (y1 - y0) / grid
        xs, ys = X[ok], Y[ok]
        touches = ok[0].any() or ok[-1].any() or ok[:, 0].any() or ok[:, -1].any()
        if not touches or region == whole:
            return (xs.min() - cx, xs.max() + cx, ys.min() - cy, ys.max() + cy)
        mx, my = 0.5 * (x1 - x0), 0.5 * (y1 - y0)
        region = (x0 - mx, x1 + mx, y0 - my, y1 + my)
    return (xs.min() - cx, xs.max() + cx, ys.min() - cy, ys.max() + cy)


def paraxial_beam_box(system, pair, light_mm):
    """The box on the first vertex plane of the paraxial beam of a point source through a path, ``None`` if empty.

    Paraxially the ray through the point ``q`` of the plane has the slope
    ``(q - L) / -L_z`` and the height ``a q + b (q - L) / -L_z`` at a surface
    (``a``, ``b`` the first row of :func:`paraxial_matrices`): each clear
    aperture lets through a disk of ``q``, and the beam is their
    intersection, which lies in the intersection of their bounding boxes.
    """
    crossings, _ = paraxial_matrices(system, pair)
    lx, ly, lz = (float(v) for v in light_mm)
    box = [-math.inf, math.inf, -math.inf, math.inf]
    for step, m in crossings:
        alpha = m[0, 0] + m[0, 1] / -lz
        if alpha == 0.0:
            continue
        r = system.surfaces[step.surface].semi_diameter_mm / abs(alpha)
        cx, cy = m[0, 1] * lx / -lz / alpha, m[0, 1] * ly / -lz / alpha
        box = [max(box[0], cx - r), min(box[1], cx + r), max(box[2], cy - r), min(box[3], cy + r)]
    if not (box[0] < box[1] and box[2] < box[3]) or not all(math.isfinite(v) for v in box):
        return None
    return tuple(box)


def _reaches(system, films, light_mm, pair, qx, qy, indices):
    p, d, _ = source_rays(light_mm, qx, qy, start_plane_mm(system))
    with np.errstate(all="ignore"):  # rays that miss a surface run to inf/NaN; ok marks them
        p, d, ok, _ = trace_path(p, d, path_steps(len(system.surfaces), pair), system.surfaces, indices, system.refracting, films)
        _, _, ahead = to_plane(p, d, system.sensor_z_mm)
    return np.asarray(ok, bool) & ahead & np.isfinite(d[2])


def spot(system, films, light_mm, pair, rays: int = 256 * 256, wavelength_nm: float | None = None, rng=None):
    """Real rays of a point source along one path to the sensor (numpy): where they land and the power they carry.

    Parameters
    ----------
    system : LensSystem
    films : sequence
        Per surface (:func:`~render.camera.lens.coatings.surface_films`).
    light_mm : (3,) float
        The source in lens coordinates (mm; ``z < 0``, in front of the lens).
    pair : (int, int) or None
        The ghost's surfaces; ``None``: the direct path.
    rays : int
        Rounded down to a square (a jittered grid over the path's beam box).
    wavelength_nm : float, optional
        Default the d line (geometry and films alike).
    rng : numpy.random.Generator, optional
        Jitters the rays over the box (default: a fixed seed).

    Returns
    -------
    x, y : arrays
        Sensor points (lens coordinates, mm) of the rays that arrive.
    power : array
        Per ray, the power per unit source intensity (sr: the solid angle times the Fresnel factors).
    """
    from .system import D_LINE_NM

    wl = D_LINE_NM if wavelength_nm is None else float(wavelength_nm)
    indices = system.indices(wl)
    box = beam_box(system, films, light_mm, pair, indices)
    if box is None:
        return np.zeros(0), np.zeros(0), np.zeros(0)
    rng = np.random.default_rng(0) if rng is None else rng
    x0, x1, y0, y1 = box
    side = max(math.isqrt(int(rays)), 1)  # a jittered grid, as the render kernel's pass
    rays = side * side
    k = np.arange(rays)
    qx = x0 + (x1 - x0) * ((k % side) + rng.random(rays)) / side
    qy = y0 + (y1 - y0) * ((k // side) + rng.random(rays)) / side
    p, d, per_area = source_rays(light_mm, qx, qy, start_plane_mm(system))
    with np.errstate(all="ignore"):
        p, d, ok, (w,) = trace_path(p, d, path_steps(len(system.surfaces), pair), system.surfaces, indices, system.refracting, films, (wl,))
        x, y, ahead = to_plane(p, d, system.sensor_z_mm)
    ok = np.asarray(ok, bool) & ahead & np.isfinite(x) & np.isfinite(y)
    power = per_area * w * (x1 - x0) * (y1 - y0) / rays
    return x[ok], y[ok], np.broadcast_to(power, ok.shape)[ok]


# ------------------------------------------------------------ paraxial
@dataclass(frozen=True)
class ParaxialGhost:
    """The paraxial ghost of a distant point through one surface pair (one wavelength).

    Attributes
    ----------
    pair : (int, int)
    matrix : (2, 2) ndarray
        ``[y, u]`` on the sensor from ``[y, u]`` on the first vertex plane
        (object space), ``u`` the slope ``dy/dz``.
    focus_mm : float
        Where the ghost of a point at infinity focuses, from the sensor
        along ``+z`` (negative: in front of it; ``inf``: afocal).
    height_ratio : float
        The ghost's centre on the sensor over the image's height, same field
        angle (negative: on the other side of the axis).
    spot_diameter_mm : float
        The ghost's disk on the sensor of an on-axis point, for a beam of the
        entrance pupil's diameter (paraxial apertures of the stop only).
    energy : float
        The two normal-incidence reflectances times the normal-incidence
        transmittances of the other surfaces crossed: the fraction of the
        light entering the pupil the ghost carries.
    """

    pair: tuple[int, int]
    matrix: np.ndarray
    focus_mm: float
    height_ratio: float
    spot_diameter_mm: float
    energy: float

    def centre_mm(self, field_deg: float, pupil_height_mm: float) -> float:
        """The ghost's centre on the sensor (mm, along the field's meridian) for a beam centred at ``pupil_height_mm`` on the first vertex plane."""
        return float(self.matrix[0, 0] * pupil_height_mm + self.matrix[0, 1] * math.tan(math.radians(field_deg)))


def paraxial_matrices(system, pair, wavelength_nm: float | None = None):
    """The paraxial trace of a path: per surface met, the 2 x 2 matrix from ``[y, u]`` on the first vertex plane to ``[y, n u]`` there.

    Returns
    -------
    crossings : list of (Step, (2, 2) ndarray)
        After each surface (its height row is the ray's height at the surface).
    sensor : (2, 2) ndarray
        ``[y, u]`` on the sensor plane.
    """
    from .system import D_LINE_NM

    indices = system.indices(D_LINE_NM if wavelength_nm is None else wavelength_nm)
    zs = system.prescription.vertices_mm()
    M = np.eye(2)  # [y, nu] with n = 1 in object space
    n, z = 1.0, 0.0
    out = []
    for step in path_steps(len(system.surfaces), pair):
        k = step.surface
        M = np.array([[1.0, (zs[k] - z) / n], [0.0, 1.0]]) @ M
        z = zs[k]
        # signed indices: negative while the light runs towards the object
        n_after = -n if step.reflect else indices[k + 1] if step.direction > 0 else -indices[k]
        c = system.surfaces[k].curvature_per_mm
        M = np.array([[1.0, 0.0], [-c * (n_after - n), 1.0]]) @ M
        n = n_after
        out.append((step, M))
    M = np.array([[1.0, (system.sensor_z_mm - z) / n], [0.0, 1.0 / n]]) @ M
    return out, M


def paraxial_ghost(system, films, pair, wavelength_nm: float | None = None) -> ParaxialGhost:
    """The :class:`ParaxialGhost` of one pair (default at the d line)."""
    from .system import D_LINE_NM

    wl = D_LINE_NM if wavelength_nm is None else float(wavelength_nm)
    crossings, M = paraxial_matrices(system, pair, wl)
    _, D = paraxial_matrices(system, None, wl)
    A, B, C = M[0, 0], M[0, 1], M[1, 0]
    focus = -A / C if C != 0.0 else math.inf
    # the beam of a distant on-axis point: the rays that pass the stop wherever the path crosses it
    stop = system.prescription.stop_index
    r_stop = system.surfaces[stop].semi_diameter_mm
    gains = [abs(m[0, 0]) for s, m in crossings if s.surface == stop]
    radius = r_stop / max(gains) if gains and max(gains) > 0 else system.surfaces[0].semi_diameter_mm
    # the image of the same field: the chief ray (height on the first plane from the entrance pupil)
    z_ep = system.entrance_pupil_z_mm
    chief = -z_ep  # y on the first plane of a unit-slope ray through the entrance pupil centre
    image = D[0, 0] * chief + D[0, 1]
    ghost = A * chief + B
    return ParaxialGhost(pair=tuple(pair), matrix=M, focus_mm=float(focus), height_ratio=float(ghost / image) if image else math.nan,
                         spot_diameter_mm=float(2.0 * abs(A) * radius), energy=normal_incidence_energy(system, films, pair, wl))


def paraxial_centre_mm(system, pair, light_mm, grid: int = 201, wavelength_nm: float | None = None) -> tuple[float, float] | None:
    """Where the paraxial ghost of a point source is centred on the sensor (mm, lens coordinates), vignetting included.

    The rays from the source over a ``grid`` x ``grid`` set of points of the
    first vertex plane, traced paraxially along the path
    (:func:`paraxial_matrices`); those whose height at every surface met is
    inside its clear aperture form the beam, and the ghost's centre is the
    mean of where they land, weighted by their solid angle. ``None`` when no
    ray passes.
    """
    crossings, M = paraxial_matrices(system, pair, wavelength_nm)
    reach = system.surfaces[0].semi_diameter_mm * 1.3
    g = np.linspace(-reach, reach, grid)
    X, Y = np.meshgrid(g, g, indexing="ij")
    lx, ly, lz = light_mm
    ux, uy = (X - lx) / -lz, (Y - ly) / -lz
    ok = np.ones(X.shape, bool)
    for step, m in crossings:
        hx, hy = m[0, 0] * X + m[0, 1] * ux, m[0, 0] * Y + m[0, 1] * uy
        ok &= hx * hx + hy * hy <= system.surfaces[step.surface].semi_diameter_mm ** 2
    if not ok.any():
        return None
    w = np.where(ok, -lz / ((X - lx) ** 2 + (Y - ly) ** 2 + lz * lz) ** 1.5, 0.0)
    sx, sy = M[0, 0] * X + M[0, 1] * ux, M[0, 0] * Y + M[0, 1] * uy
    return float((w * sx).sum() / w.sum()), float((w * sy).sum() / w.sum())


def normal_incidence_energy(system, films, pair, wavelength_nm: float) -> float:
    """The path's Fresnel factor at normal incidence: the reflectances at the pair, the transmittances elsewhere."""
    indices = system.indices(wavelength_nm)
    w = 1.0
    for step in path_steps(len(system.surfaces), pair):
        n1, n2, layers = sides(step, indices, films)
        if step.reflect:
            w *= float(reflectance(1.0, n1, n2, layers or (), wavelength_nm)[2])
        elif system.refracting[step.surface] and layers is not None:
            w *= float(transmittance(1.0, n1, n2, layers, wavelength_nm))
    return w


def ghost_table(system, films, wavelength_nm: float | None = None, pixel_mm: float | None = None) -> list[ParaxialGhost]:
    """Every pair's :class:`ParaxialGhost`, brightest first: by energy per area of its disk (floored at ``pixel_mm`` square)."""
    floor = (pixel_mm or system.pixel_pitch_mm) ** 2
    ghosts = [paraxial_ghost(system, films, pair, wavelength_nm) for pair in ghost_pairs(films)]
    return sorted(ghosts, key=lambda g: -g.energy / max(g.spot_diameter_mm ** 2, floor))
