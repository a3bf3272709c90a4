"""The outside reference for real lenses: every number computed by rayoptics.

The acceptance tests of the lens model (first-order data, distortion, spot
size, colour, relative illumination) compare against these functions. Each
builds the lens in rayoptics:

* a ``.zmx`` with rayoptics' own Zemax reader (``rayoptics.zemax.zmxread``):
  parse and optics both independent of ours;
* a ``.dat`` or ``.json`` from the surfaces :func:`render.camera.lens.read.read_prescription`
  parsed (rayoptics reads neither format), so only the parse is shared:
  the optics (paraxial solve, stop, real rays) is rayoptics'.

Glass comes from the same ``opticalglass`` catalogues in both (the data, not
the optics). Conventions: lengths in mm; the axis is +z towards the image;
an object at field angle ``theta`` lies towards +y, its rays travel along
``(0, -sin theta, cos theta)`` and its image lands at negative y (the lens
inverts). The stop for an f-number is rayoptics' own: the height at the
stop of the paraxial marginal ray of its ``f/#`` pupil spec.

Real rays are traced one by one with ``rayoptics.raytr.raytrace.trace``
with ``check_apertures=True``: a ray is lost at any clear aperture (the
surfaces' semi-diameters), at total internal reflection or when it misses
a surface. A collimated beam is sampled on the plane of the first vertex,
first coarsely over the whole first surface, then on a fine grid over the
box the surviving coarse rays span (grown by one coarse cell): every ray
that gets through is on the fine grid, each standing for the same area of
the beam.
"""

from __future__ import annotations

import functools
import logging
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from render.camera.lens.read import read_prescription

F_NM, D_NM, C_NM = 486.1327, 587.5618, 656.2725
#: stands for an object at infinity in rayoptics (what its own Zemax reader uses)
FAR_MM = 1e10
#: rays start this far in front of the first vertex (beyond any first-surface sag of the shipped lenses)
START_MM = 50.0


def _quiet_rayoptics():
    # rayoptics' Zemax reader logs every command it skips to ./zmx_read_lens.log: keep it from writing files
    logging.getLogger("rayoptics").setLevel(logging.WARNING)
    logging.getLogger("rayoptics.zemax.zmxread").setLevel(logging.WARNING)


def _medium(glass):
    from opticalglass import glassfactory, opticalmedium

    if glass is None:
        return opticalmedium.Air()
    if glass.catalogue == "fixed":
        return opticalmedium.ConstantIndex(glass.nd, glass.name)
    if glass.catalogue == "model":
        raise NotImplementedError("model glass: build the reference from a .zmx (rayoptics reads ___BLANK itself)")
    return glassfactory.create_glass(glass.name, glass.catalogue)


def _from_surfaces(path: str):
    """A rayoptics model of the surfaces our reader parsed (for .dat and .json)."""
    from rayoptics.elem.surface import Circular
    from rayoptics.optical.opticalmodel import OpticalModel

    p = read_prescription(path)
    opm = OpticalModel()
    opm.radius_mode = True
    sm = opm["seq_model"]
    sm.gaps[0].thi = FAR_MM
    for i, s in enumerate(p.surfaces):
        sm.add_surface([0.0 if math.isinf(s.radius_mm) else s.radius_mm, s.thickness_mm, _medium(s.medium)])
        ifc = sm.ifcs[sm.cur_surface]
        if s.conic or s.aspheric:
            from rayoptics.elem import profiles

            ifc.profile = profiles.EvenPolynomial(r=s.radius_mm if math.isfinite(s.radius_mm) else 0.0, cc=s.conic, coefs=list(s.aspheric))
        ifc.clear_apertures = [Circular(radius=s.semi_diameter_mm)]
        ifc.set_max_aperture(s.semi_diameter_mm)
        if s.stop:
            sm.set_stop()
    sm.do_apertures = False
    return opm


def read_zmx(path: str):
    """The OpticalModel rayoptics' own Zemax reader makes of ``path``, untouched."""
    from rayoptics.zemax import zmxread

    _quiet_rayoptics()
    opm, _ = zmxread.read_lens_file(Path(path))
    return opm


def _from_zmx(path: str):
    opm = read_zmx(path)
    opm["seq_model"].gaps[0].thi = FAR_MM
    return opm


@dataclass
class RefLens:
    """A rayoptics model of one lens file and the stop it was given."""

    opm: object
    #: rayoptics interface index of the stop (ours + 1: rayoptics counts the object surface)
    stop: int
    stop_semi_diameter_mm: float

    @property
    def sm(self):
        return self.opm["seq_model"]

    def fod(self, wavelength_nm: float = D_NM):
        """rayoptics' FirstOrderData at ``wavelength_nm`` for the model's current pupil and conjugates.

        rayoptics' paraxial trace takes each surface's power from the index
        step at the model's *reference* wavelength (``update_model`` stores it)
        and only the ratios of indices at the wavelength asked for: left so,
        its first-order data would be nearly achromatic. So the reference
        wavelength is switched to ``wavelength_nm`` for the computation.
        """
        from rayoptics.parax.firstorder import compute_first_order

        wavelength_nm = _wavelength(self, wavelength_nm)
        sr = self.opm["optical_spec"]["wvls"]
        saved = sr.reference_wvl
        sr.reference_wvl = sr.wavelengths.index(wavelength_nm)
        self.opm.update_model()
        try:
            return compute_first_order(self.opm, self.stop, wavelength_nm).fod
        finally:
            sr.reference_wvl = saved
            self.opm.update_model()

    def set_image_plane(self, distance_mm: float):
        self.sm.gaps[-1].thi = float(distance_mm)
        self.opm.update_model()

    def set_object_gap(self, distance_mm: float):
        """Put the object surface ``distance_mm`` in front of the first vertex (rayoptics caches its transforms: update them)."""
        self.sm.gaps[0].thi = float(distance_mm)
        self.opm.update_model()


def _set_wavelengths(opm, wavelengths_nm):
    """Make rayoptics tabulate its indices at these wavelengths (it traces at no other)."""
    from rayoptics.raytr.opticalspec import WvlSpec

    wl = sorted(set(float(w) for w in wavelengths_nm))
    opm["optical_spec"]["wvls"] = WvlSpec([(w, 1.0) for w in wl], ref_wl=wl.index(D_NM) if D_NM in wl else 0)
    opm.update_model()


def _wavelength(ref: "RefLens", wavelength_nm: float) -> float:
    """``wavelength_nm``, added to the model's wavelengths when it is new."""
    wavelength_nm = float(wavelength_nm)
    if wavelength_nm not in ref.sm.wvlns:
        _set_wavelengths(ref.opm, list(ref.sm.wvlns) + [wavelength_nm])
    return wavelength_nm


def _set_pupil(opm, key, value):
    from rayoptics.raytr.opticalspec import PupilSpec

    osp = opm["optical_spec"]
    osp["pupil"] = PupilSpec(osp, key=key, value=value)
    opm.update_model()


@functools.lru_cache(maxsize=32)
def lens(path: str, f_number: float | None = None) -> RefLens:
    """The lens in ``path`` built in rayoptics, its stop set for ``f_number`` (None: the file's stop).

    With an f-number, rayoptics' ``('image', 'f/#')`` pupil spec at infinite
    conjugates gives the paraxial marginal ray; its height at the stop is the
    stop's semi-diameter, which then becomes the stop's clear aperture. The
    image plane is at rayoptics' paraxial focus at the d line.
    """
    _quiet_rayoptics()
    opm = _from_zmx(path) if path.endswith(".zmx") else _from_surfaces(path)
    _set_wavelengths(opm, (F_NM, D_NM, C_NM))
    sm = opm["seq_model"]
    stop = sm.stop_surface
    if f_number is not None:
        _set_pupil(opm, ["image", "f/#"], float(f_number))
        from rayoptics.parax.firstorder import compute_first_order

        sd = abs(compute_first_order(opm, stop, D_NM).ax_ray[stop][0])
    else:
        sd = sm.ifcs[stop].clear_apertures[0].radius
    for ca in sm.ifcs[stop].clear_apertures:
        ca.radius = sd
    sm.ifcs[stop].set_max_aperture(sd)
    ref = RefLens(opm, stop, float(sd))
    # the pupil spec that rayoptics' real-ray helpers and first-order data use: the entrance pupil of this stop
    _set_pupil(opm, ["object", "epd"], 1.0)
    epd = sd / abs(compute_first_order_ray(ref)[stop][0])  # paraxial heights scale with the pupil: EPD 1 puts sd / EPD at the stop
    _set_pupil(opm, ["object", "epd"], epd)
    ref.set_image_plane(ref.fod().bfl)
    return ref


def compute_first_order_ray(ref: RefLens, wavelength_nm: float = D_NM):
    from rayoptics.parax.firstorder import compute_first_order

    return compute_first_order(ref.opm, ref.stop, wavelength_nm).ax_ray


def first_order(path, f_number=None, object_distance_mm=math.inf, wavelength_nm=D_NM) -> dict:
    """rayoptics' first-order data of the lens, in our names and conventions (positions from the first vertex).

    Returns
    -------
    dict
        ``efl_mm``, ``bfl_mm``, ``stop_semi_diameter_mm``, ``entrance_pupil``
        and ``exit_pupil`` (each ``{"position_mm", "diameter_mm"}``),
        ``f_number`` (EFL / EPD at infinity), ``working_f_number`` (rayoptics
        ``fno`` with the object at ``object_distance_mm`` from the first
        vertex), ``image_distance_mm`` (rayoptics ``img_dist``).
    """
    ref = lens(str(path), f_number)
    sm = ref.sm
    length = sum(g.thi for g in sm.gaps[1:-1])
    inf = ref.fod(wavelength_nm)
    saved = sm.gaps[0].thi, sm.gaps[-1].thi
    try:
        sm.gaps[0].thi = FAR_MM if math.isinf(object_distance_mm) else float(object_distance_mm)
        ref.opm.update_model()
        at = ref.fod(wavelength_nm)
        sm.gaps[-1].thi = at.img_dist  # rayoptics measures exp_dist through the image surface: put it at the image
        ref.opm.update_model()
        at = ref.fod(wavelength_nm)
    finally:
        sm.gaps[0].thi, sm.gaps[-1].thi = saved
        ref.opm.update_model()
    return {"efl_mm": inf.efl, "bfl_mm": inf.bfl, "stop_semi_diameter_mm": ref.stop_semi_diameter_mm,
            "entrance_pupil": {"position_mm": inf.enp_dist, "diameter_mm": 2.0 * inf.enp_radius},
            "exit_pupil": {"position_mm": length + at.exp_dist, "diameter_mm": 2.0 * at.exp_radius},
            "f_number": inf.efl / (2.0 * inf.enp_radius), "working_f_number": at.fno, "image_distance_mm": at.img_dist}


# --- real rays --------------------------------------------------------------------------------------------------

def _trace_one(sm, pt0, dir0, wavelength_nm, check=True):
    from rayoptics.raytr import raytrace
    from rayoptics.raytr.traceerror import TraceError

    try:
        ray, _, _ = raytrace.trace(sm, pt0, dir0, wavelength_nm, check_apertures=check)
    except TraceError:
        return None
    return ray


def _start(field_deg: float, xy: np.ndarray):
    """Start point (object-interface coordinates, START_MM before the first vertex) and direction of rays crossing the first vertex's plane at ``xy``."""
    t = math.radians(field_deg)
    d = np.array([0.0, -math.sin(t), math.cos(t)])
    return xy + START_MM * math.tan(t) * np.array([0.0, 1.0]), d


def _beam_at(ref: RefLens, field_deg, wavelength_nm, xy):
    """Image-plane points of the rays of a collimated beam through the first-vertex-plane points ``xy`` (N, 2); NaN where lost."""
    sm = ref.sm
    wavelength_nm = _wavelength(ref, wavelength_nm)
    saved = sm.gaps[0].thi
    ref.set_object_gap(START_MM)
    try:
        out = np.full((len(xy), 2), np.nan)
        for k, p in enumerate(xy):
            pt, d = _start(field_deg, p)
            ray = _trace_one(sm, np.array([pt[0], pt[1], 0.0]), d, wavelength_nm)
            if ray is not None:
                out[k] = ray[-1][0][:2]
    finally:
        ref.set_object_gap(saved)
    return out


def _grid(x0, x1, y0, y1, n):
    xs = x0 + (np.arange(n) + 0.5) * (x1 - x0) / n
    ys = y0 + (np.arange(n) + 0.5) * (y1 - y0) / n
    gx, gy = np.meshgrid(xs, ys)
    return np.column_stack([gx.ravel(), gy.ravel()]), (x1 - x0) * (y1 - y0) / (n * n)


@dataclass
class Beam:
    """The rays of a collimated beam that get through the lens."""

    points_mm: np.ndarray  #: (N, 2) on the image plane
    cell_area_mm2: float  #: area each ray stands for on the first vertex's plane (perpendicular to the axis)

    @property
    def area_mm2(self) -> float:
        """Area of the beam that passes, on the plane of the first vertex."""
        return len(self.points_mm) * self.cell_area_mm2

    @property
    def centroid_mm(self) -> np.ndarray:
        return self.points_mm.mean(axis=0)


def beam(ref: RefLens, field_deg: float, wavelength_nm: float = D_NM, coarse: int = 24, fine: int = 48) -> Beam:
    """A collimated beam at ``field_deg`` sampled as the module docstring says (``coarse``^2 then ``fine``^2 rays)."""
    r1 = ref.sm.ifcs[1].surface_od()
    xy, _ = _grid(-r1, r1, -r1, r1, coarse)
    hit = ~np.isnan(_beam_at(ref, field_deg, wavelength_nm, xy)[:, 0])
    if not hit.any():
        raise ValueError(f"no ray of the beam at {field_deg} deg gets through the lens")
    cell = 2.0 * r1 / coarse
    lo, hi = xy[hit].min(axis=0) - cell, xy[hit].max(axis=0) + cell
    xy, area = _grid(lo[0], hi[0], lo[1], hi[1], fine)
    pts = _beam_at(ref, field_deg, wavelength_nm, xy)
    return Beam(pts[~np.isnan(pts[:, 0])], area)


def beam_area_mm2(ref: RefLens, field_deg: float, wavelength_nm: float = D_NM, azimuths: int = 120, steps: int = 40) -> float:
    """Area (mm^2, on the plane of the first vertex) of the collimated beam at ``field_deg`` that passes every clear aperture.

    Counting grid cells leaves an error of about one cell per boundary
    cell (0.5 % at 48 x 48); this finds the boundary instead: from the mean
    start point of the rays that pass, along ``azimuths`` directions, the
    radius where rays stop passing, by bisection (``steps`` halvings), and
    integrates ``r^2 / 2`` over the azimuth (the beam, an intersection of
    the apertures' images, is star-shaped about that point). The periodic
    trapezoid rule is exact to O(1/azimuths^2) at the boundary's corners:
    ~1e-4 here.
    """
    sm = ref.sm
    wavelength_nm = _wavelength(ref, wavelength_nm)
    r1 = sm.ifcs[1].surface_od()
    xy, _ = _grid(-r1, r1, -r1, r1, 32)
    inside = xy[~np.isnan(_beam_at(ref, field_deg, wavelength_nm, xy)[:, 0])]
    centre = inside.mean(axis=0)
    phi = 2.0 * np.pi * np.arange(azimuths) / azimuths
    unit = np.column_stack([np.cos(phi), np.sin(phi)])
    lo, hi = np.zeros(azimuths), np.full(azimuths, 2.0 * r1)
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        ok = ~np.isnan(_beam_at(ref, field_deg, wavelength_nm, centre + mid[:, None] * unit)[:, 0])
        lo, hi = np.where(ok, mid, lo), np.where(ok, hi, mid)
    r = 0.5 * (lo + hi)
    return float(0.5 * np.sum(r * r) * 2.0 * np.pi / azimuths)


def _paraxial_image_plane(ref: RefLens, wavelength_nm: float) -> float:
    return ref.fod(wavelength_nm).bfl


@dataclass
class Centroid:
    """Where the real rays of a distant point land, against the paraxial image height."""

    x_mm: float
    y_mm: float
    paraxial_y_mm: float  #: -EFL tan(theta) at the same wavelength
    rays: int

    @property
    def distortion_percent(self) -> float:
        if self.paraxial_y_mm == 0.0:
            return 0.0  # on the axis: the limit (distortion grows as the field squared)
        return 100.0 * (self.y_mm - self.paraxial_y_mm) / self.paraxial_y_mm


def real_ray_centroid_on_paraxial_image(path, f_number, field_deg, wavelength_nm=D_NM, fine=48) -> Centroid:
    """Centroid of the real rays of a distant point at ``field_deg`` on the paraxial image plane at ``wavelength_nm``.

    The image plane is rayoptics' paraxial rear focal plane at that
    wavelength; the stop is set for ``f_number``. ``fine`` squared rays
    sample the beam.
    """
    ref = lens(str(path), f_number)
    ref.set_image_plane(_paraxial_image_plane(ref, wavelength_nm))
    try:
        b = beam(ref, field_deg, wavelength_nm, fine=fine)
        efl = ref.fod(wavelength_nm).efl
    finally:
        ref.set_image_plane(_paraxial_image_plane(ref, D_NM))
    c = b.centroid_mm
    return Centroid(float(c[0]), float(c[1]), -efl * math.tan(math.radians(field_deg)), len(b.points_mm))


def rms_spot_radius(path, f_number, field_deg, wavelength_nm=D_NM, image_plane="paraxial", fine=48) -> float:
    """RMS distance (mm) of the real rays of a distant point from their centroid.

    ``image_plane``: a distance in mm from the last vertex, ``"paraxial"``
    (rayoptics' paraxial focus at ``wavelength_nm``) or ``"best"`` (the plane
    that minimises the RMS radius: the rays are straight after the last
    surface, so the RMS radius is a quadratic in the plane's position and its
    minimum is found exactly from two planes).
    """
    ref = lens(str(path), f_number)
    z0 = _paraxial_image_plane(ref, wavelength_nm)
    try:
        if image_plane == "best":
            ref.set_image_plane(z0)
            a = beam(ref, field_deg, wavelength_nm, fine=fine).points_mm
            ref.set_image_plane(z0 + 1.0)
            b = beam(ref, field_deg, wavelength_nm, fine=fine).points_mm
            if len(a) != len(b):
                raise ValueError("the beam changed between the two planes")
            # p(z) = a + (b - a)(z - z0): minimise the spread of p about its mean
            da, db = a - a.mean(axis=0), (b - a) - (b - a).mean(axis=0)
            s = -np.sum(da * db) / np.sum(db * db)
            p = da + s * db
        else:
            ref.set_image_plane(z0 if image_plane == "paraxial" else float(image_plane))
            p = beam(ref, field_deg, wavelength_nm, fine=fine).points_mm
            p = p - p.mean(axis=0)
    finally:
        ref.set_image_plane(_paraxial_image_plane(ref, D_NM))
    return float(np.sqrt(np.mean(np.sum(p * p, axis=1))))


def _chief_ray_height(ref: RefLens, field_deg: float, wavelength_nm: float) -> float:
    """Image-plane height of the real ray through the centre of the stop (secant iteration on its first-vertex-plane height)."""
    sm = ref.sm
    wavelength_nm = _wavelength(ref, wavelength_nm)
    enp = ref.fod(wavelength_nm).enp_dist
    saved = sm.gaps[0].thi
    ref.set_object_gap(START_MM)

    def at_stop(y):
        pt, d = _start(field_deg, np.array([0.0, y]))
        ray = _trace_one(sm, np.array([pt[0], pt[1], 0.0]), d, wavelength_nm, check=False)
        return ray[ref.stop][0][1], ray[-1][0][1]

    try:
        y0 = enp * math.tan(math.radians(field_deg))  # the paraxial chief ray's height on the first vertex's plane
        y1 = y0 + 0.01
        f0, f1 = at_stop(y0)[0], at_stop(y1)[0]
        for _ in range(50):
            if f1 == f0 or abs(f1) < 1e-10:
                break
            y0, y1, f0 = y1, y1 - f1 * (y1 - y0) / (f1 - f0), f1
            f1 = at_stop(y1)[0]
        return float(at_stop(y1)[1])
    finally:
        ref.set_object_gap(saved)


def lateral_colour(path, field_deg, f_number=None, fine=48) -> dict:
    """Lateral colour at ``field_deg``: image height at 486.13 nm minus at 656.27 nm, on the paraxial focal plane at the d line (mm).

    Returns ``{"chief_ray_mm": ...}`` (the real chief rays, Zemax's
    definition) and, with an ``f_number``, ``"centroid_mm"`` (the centroids
    of the real beams, what a rendered image shows).
    """
    ref = lens(str(path), f_number)
    out = {"chief_ray_mm": _chief_ray_height(ref, field_deg, F_NM) - _chief_ray_height(ref, field_deg, C_NM)}
    if f_number is not None:
        out["centroid_mm"] = float(beam(ref, field_deg, F_NM, fine=fine).centroid_mm[1] - beam(ref, field_deg, C_NM, fine=fine).centroid_mm[1])
    return out


def longitudinal_colour(path) -> float:
    """Paraxial focus shift from 486.13 to 656.27 nm: BFL(656.27) - BFL(486.13), mm (positive: red focuses farther)."""
    ref = lens(str(path))
    return float(ref.fod(C_NM).bfl - ref.fod(F_NM).bfl)


def relative_illumination(path, f_number, field_deg, wavelength_nm=D_NM, step_deg=0.25, fine=48) -> dict:
    """Image irradiance of a uniform distant field at ``field_deg``, relative to the axis.

    A distant source patch of radiance L and solid angle ``dOmega = sin(t)
    dt dphi`` at field ``t`` sends through the lens the flux ``L A(t) cos(t)
    dOmega``: ``A(t)`` is the area of the collimated beam that passes every
    clear aperture, counted on the plane of the first vertex (rays x cell
    area), and ``cos(t)`` turns it into the beam's cross-section. The patch
    lands on the image area ``h dh dphi``, ``h(t)`` the radial height of the
    beam's centroid. So ``E(t) = L A(t) cos(t) sin(t) / (h h'(t))``, ``h'``
    by central differences over ``step_deg``; on the axis ``sin(t) / h ->
    1 / h'(0)``. Without distortion, ``h = f tan(t)`` and this is ``A(t)
    cos^4(t) / f^2``: the cos^4 law times the vignetting ``A(t) / A(0)``.
    ``A`` comes from :func:`beam_area_mm2` (its boundary, ~1e-4), ``h`` from
    the centroids of ``fine``^2-ray beams.

    Returns
    -------
    dict
        ``relative_illumination`` (E(t) / E(0)), ``vignetting`` (A(t) / A(0)),
        ``cos4`` (cos^4 t).
    """
    e0, a0 = _irradiance(str(path), f_number, 0.0, wavelength_nm, step_deg, fine)
    e, a = _irradiance(str(path), f_number, float(field_deg), wavelength_nm, step_deg, fine)
    return {"relative_illumination": e / e0, "vignetting": a / a0, "cos4": math.cos(math.radians(field_deg)) ** 4}


@functools.lru_cache(maxsize=64)
def _irradiance(path: str, f_number, t: float, wavelength_nm, dt: float, fine: int) -> tuple[float, float]:
    """(E(t) / L, A(t)) of :func:`relative_illumination`; cached: every field of a lens shares the axis's."""
    ref = lens(path, f_number)

    def height(t):
        return abs(float(beam(ref, t, wavelength_nm, fine=fine).centroid_mm[1]))

    a = beam_area_mm2(ref, t, wavelength_nm)
    if t == 0.0:
        slope = height(dt) / math.radians(dt)
        return a / slope**2, a
    slope = (height(t + dt) - height(t - dt)) / math.radians(2 * dt)
    return a * math.cos(math.radians(t)) * math.sin(math.radians(t)) / (height(t) * slope), a


def parallel_ray_heights(path, y_mm, wavelength_nm=D_NM) -> np.ndarray:
    """Heights at every lens surface of the real ray entering parallel to the axis at ``y_mm`` (no apertures)."""
    r = lens(str(path))
    wavelength_nm = _wavelength(r, wavelength_nm)
    saved = r.sm.gaps[0].thi
    r.set_object_gap(START_MM)
    try:
        ray = _trace_one(r.sm, np.array([0.0, float(y_mm), 0.0]), np.array([0.0, 0.0, 1.0]), wavelength_nm, check=False)
    finally:
        r.set_object_gap(saved)
    return np.array([seg[0][1] for seg in ray[1:-1]])


def stop_edge_ray_passes(ref: RefLens, samples: int = 64) -> bool:
    """Whether every real ray of the axial beam from infinity, out to the one through the stop's edge, passes every clear aperture.

    The edge ray is found by bisection on its entering height (rays traced
    without apertures); then ``samples`` rays from the axis out to it are
    traced with every clear aperture.
    """
    sm = ref.sm
    saved = sm.gaps[0].thi
    ref.set_object_gap(START_MM)

    def trace(y, check):
        return _trace_one(sm, np.array([0.0, y, 0.0]), np.array([0.0, 0.0, 1.0]), D_NM, check=check)

    try:
        lo, hi = 0.0, sm.ifcs[1].surface_od()
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            ray = trace(mid, False)
            if ray is not None and abs(ray[ref.stop][0][1]) <= ref.stop_semi_diameter_mm:
                lo = mid
            else:
                hi = mid
        return all(trace(lo * k / samples, True) is not None for k in range(1, samples + 1))
    finally:
        ref.set_object_gap(saved)


def paraxial_object_angle_deg(path, image_height_mm, object_distance_mm=math.inf) -> float:
    """rayoptics' object-space angle (deg) of the paraxial chief ray to ``image_height_mm`` on the paraxial image (``obj_ang``)."""
    from rayoptics.raytr.opticalspec import FieldSpec

    r = lens(str(path))
    osp, sm = r.opm["optical_spec"], r.sm
    saved = osp["fov"], sm.gaps[0].thi, sm.gaps[-1].thi
    try:
        sm.gaps[0].thi = FAR_MM if math.isinf(object_distance_mm) else float(object_distance_mm)
        r.opm.update_model()
        sm.gaps[-1].thi = r.fod().img_dist  # the image-height field spec is measured on the image surface
        osp["fov"] = FieldSpec(osp, key=["image", "height"], value=float(image_height_mm), flds=[0.0, float(image_height_mm)])
        r.opm.update_model()
        return abs(r.fod().obj_ang)
    finally:
        osp["fov"], sm.gaps[0].thi, sm.gaps[-1].thi = saved
        r.opm.update_model()


@dataclass
class Wavefront:
    """rayoptics' wavefront of one field: per ray that passes, its pupil coordinates, OPD and Debye direction.

    ``opd_waves`` is rayoptics' OPD (``RayGrid``, referred to the sphere
    about the chief ray's image point), with the sign turned to the path
    length of the ray minus the chief ray's (rayoptics counts the reference
    minus the ray: its PSF centroid then falls on the geometric spot's
    centroid only with the sign turned). ``direction`` is the unit vector
    from the ray's point on that sphere to the chief ray's image point (the
    Debye integral's variable, not the ray's own direction, which misses
    the point by its aberration). ``image_points`` are where the rays meet
    the image plane (x, y, mm).
    """

    pupil: np.ndarray  # (K, 2) rayoptics' relative entrance-pupil coordinates, a uniform grid
    opd_waves: np.ndarray  # (K,)
    direction: np.ndarray  # (K, 3)
    image_point: np.ndarray  # (3,) the chief ray's
    image_points: np.ndarray  # (K, 2)


def wavefront(path: str, f_number: float, field_deg: float, wavelength_nm: float = D_NM, num_rays: int = 96) -> Wavefront:
    """rayoptics' wavefront (``analyses.RayGrid``) of the object at infinity ``field_deg`` off axis, image at paraxial focus."""
    from rayoptics.raytr import analyses
    from rayoptics.raytr.opticalspec import FieldSpec

    ref = lens(path, f_number)
    opm = ref.opm
    wavelength_nm = _wavelength(ref, wavelength_nm)
    osp = opm["optical_spec"]
    saved = osp["fov"]
    osp["fov"] = FieldSpec(osp, key=("object", "angle"), value=float(field_deg), flds=[0.0, 1.0], is_relative=True)
    opm.update_model()
    try:
        fld = osp["fov"].fields[1]
        grid = analyses.RayGrid(opm, f=fld, wl=wavelength_nm, num_rays=num_rays, value_if_none=np.nan)
        image_pt, _, radius = fld.ref_sphere[0], fld.ref_sphere[1], fld.ref_sphere[2]
        rows = []
        for i, row in enumerate(grid.grid_pkg[0]):
            for j, (px, py, pkg) in enumerate(row):
                opd = grid.grid[2][i][j]
                if pkg is None or not np.isfinite(opd):
                    continue
                p = np.asarray(pkg[0][-1][0], float)  # on the image plane, in its frame
                d = np.asarray(pkg[0][-1][1], float)
                w = p - image_pt  # back along the ray to the reference sphere about the image point
                b, c = d @ w, w @ w - radius * radius
                q = p + d * (-b - math.sqrt(b * b - c))
                s = (image_pt - q) / np.linalg.norm(image_pt - q)
                rows.append((px, py, -opd, *s, p[0], p[1]))
    finally:
        osp["fov"] = saved
        opm.update_model()
    a = np.array(rows)
    return Wavefront(a[:, :2], a[:, 2], a[:, 3:6], np.asarray(image_pt, float), a[:, 6:8])
