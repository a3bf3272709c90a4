"""Aberrations of a lens from real rays: what ``render lens`` prints and draws.

Every quantity is traced with :mod:`render.camera.lens.trace` through a
:class:`~render.camera.lens.system.LensSystem` (the lens at its f-number,
focused at ``focus_distance_m``, in front of its sensor):

* **distortion** against the object-side field angle: the chief ray's
  image radius ``r`` against the paraxial one ``r0(theta)``, the tangent
  law scaled by the mapping's slope at the axis, in percent;
* **longitudinal spherical aberration**: where the real marginal ray (the
  highest axial ray that passes every aperture) crosses the axis, minus
  the paraxial focus (a ray at 1e-4 of the pupil's radius), mm;
* **longitudinal colour**: the paraxial focus at C (656.27 nm) minus F
  (486.13 nm), mm (positive: red focuses farther);
* **lateral colour**: on the sensor, the F chief ray's radius minus the C
  one's, for the object at 0.9 of the half-diagonal field, micrometres;
* **relative illumination**: the projected solid angle of what the lens
  passes, seen from the sensor point (``integral cos^4 / d^2`` over the
  rear plane, a grid over the exit-pupil box), relative to the axis
  (geometric: no Fresnel reflection);
* **transmission** (:mod:`render.camera.lens.fresnel`): the Fresnel
  transmission of the ray along the axis (``transmission_axial``), and per
  field the mean over the rays that pass, weighted by their share of the
  irradiance (``cos^4 / d^2``); the **T-stop** ``N / sqrt(transmission_axial)``.

For an object at a finite distance the axial rays start at the object point
and aim at points of the entrance pupil's plane (paraxially, where the
entrance pupil is); at infinity they are parallel to the axis.
"""

from __future__ import annotations

import math

import numpy as np

from .coatings import surface_films
from .fresnel import path_transmittance
from .system import D_LINE_NM, LensSystem
from .trace import trace

F_LINE_NM = 486.13
C_LINE_NM = 656.27
#: grid over the exit-pupil box for the relative illumination (per side)
ILLUMINATION_GRID = 160


def _axial_rays(system: LensSystem, heights, wavelength_nm: float, incidence: list | None = None):
    """Meridional rays from the axial object point through entrance-pupil heights (mm), traced to the image side."""
    h = np.asarray(heights, float)
    z_ep = system.entrance_pupil_z_mm
    if math.isinf(system.focus_distance_m):
        start = (h, np.zeros_like(h), np.full_like(h, -1.0))
        d = (np.zeros_like(h), np.zeros_like(h), np.ones_like(h))
    else:
        z_obj = z_ep - system.focus_distance_m * 1e3
        n = np.sqrt(h * h + (z_ep - z_obj) ** 2)
        start = (np.zeros_like(h), np.zeros_like(h), np.full_like(h, z_obj))
        d = (h / n, np.zeros_like(h), (z_ep - z_obj) / n)
    return trace(start, d, system.surfaces, system.indices(wavelength_nm), system.refracting, reverse=False, incidence=incidence)


def axis_crossing_mm(system: LensSystem, height_mm: float, wavelength_nm: float) -> float:
    """Where a meridional axial ray through entrance-pupil height ``height_mm`` crosses the axis (lens z, mm)."""
    p, d, ok = _axial_rays(system, [height_mm], wavelength_nm)
    if not ok[0]:
        return math.nan
    return float(p[2][0] - p[0][0] * d[2][0] / d[0][0])


def paraxial_focus_mm(system: LensSystem, wavelength_nm: float = D_LINE_NM) -> float:
    return axis_crossing_mm(system, 1e-4 * system.first_order.entrance_pupil.diameter_mm / 2, wavelength_nm)


def marginal_height_mm(system: LensSystem) -> float:
    """Entrance-pupil height of the real marginal ray: the highest axial ray that passes every aperture (bisection)."""
    lo, hi = 0.0, system.first_order.entrance_pupil.diameter_mm  # twice the paraxial radius: beyond any real one
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if math.isfinite(axis_crossing_mm(system, mid, D_LINE_NM)) else (lo, mid)
    return lo


def longitudinal_spherical_mm(system: LensSystem) -> float:
    """Marginal minus paraxial focus (d line), mm."""
    return axis_crossing_mm(system, marginal_height_mm(system), D_LINE_NM) - paraxial_focus_mm(system)


def longitudinal_colour_mm(system: LensSystem) -> float:
    """Paraxial focus shift from F to C (486.13 to 656.27 nm), mm: positive when red focuses farther."""
    return paraxial_focus_mm(system, C_LINE_NM) - paraxial_focus_mm(system, F_LINE_NM)


def chief_field_at(system: LensSystem, wavelength_nm: float, radii_mm) -> np.ndarray:
    """Object-side field angle (rad) of the chief ray reaching sensor radii ``radii_mm`` (:meth:`LensSystem.chief_field_angle`)."""
    return system.chief_field_angle(wavelength_nm, radii_mm)


def half_field_deg(system: LensSystem) -> float:
    """Object-side field angle of the image corner, or of the image circle's edge when that is nearer."""
    return math.degrees(float(chief_field_at(system, D_LINE_NM, [system.field_radius_mm])[0]))


def radius_at_field(system: LensSystem, wavelength_nm: float, theta_rad) -> np.ndarray:
    """Sensor radius (mm) of the chief ray leaving at field angles ``theta_rad`` (inverse of :func:`chief_field_at`).

    NaN for a field beyond the sensor's corner.
    """
    r = np.linspace(0.0, system.r_max_mm, 257)
    th = chief_field_at(system, wavelength_nm, r)
    # beyond the sensor's corner (the table's end) there is no answer: NaN, not the corner's radius
    return np.interp(np.asarray(theta_rad, float), th, r, right=np.nan)


def distortion_curve(system: LensSystem, samples: int = 21) -> np.ndarray:
    """(samples, 2): field angle (deg) and distortion (percent) from the axis to the image corner (or circle)."""
    r = np.linspace(0.0, system.field_radius_mm, samples)
    theta = chief_field_at(system, D_LINE_NM, r)
    small = system.field_radius_mm * 1e-4
    slope = small / math.tan(float(chief_field_at(system, D_LINE_NM, [small])[0]))
    with np.errstate(invalid="ignore", divide="ignore"):
        pct = np.where(theta > 0, 100.0 * (r - slope * np.tan(theta)) / (slope * np.tan(theta)), 0.0)
    return np.stack([np.degrees(theta), pct], axis=-1)


def lateral_colour_um(system: LensSystem, field: float = 0.9) -> float:
    theta = math.radians(field * half_field_deg(system))
    return float((radius_at_field(system, F_LINE_NM, [theta])[0] - radius_at_field(system, C_LINE_NM, [theta])[0]) * 1e3)


def projected_solid_angle(system: LensSystem, radius_mm: float, wavelength_nm: float = D_LINE_NM) -> float:
    """``integral cos^4(theta) / d^2 dA`` over the rays from sensor radius ``radius_mm`` that pass (sr): E / L."""
    x0, x1, y0, y1 = system.pupil_box(radius_mm)
    if x1 <= x0 or y1 <= y0:
        return 0.0
    g = (np.arange(ILLUMINATION_GRID) + 0.5) / ILLUMINATION_GRID
    X, Y = np.meshgrid(x0 + (x1 - x0) * g, y0 + (y1 - y0) * g, indexing="ij")
    _, _, ok, cos = system.trace_from_sensor(radius_mm, 0.0, X, Y, wavelength_nm)
    d = system.rear_distance_mm
    return float(np.mean(np.where(ok, cos ** 4, 0.0)) * (x1 - x0) * (y1 - y0) / (d * d))


def transmission_axial(system: LensSystem, films, wavelength_nm: float = D_LINE_NM) -> float:
    """Fresnel transmission of the ray along the axis (normal incidence at every surface).

    ``films``: per surface, from :func:`render.camera.lens.coatings.surface_films`.
    """
    incidence = []
    _, _, ok = _axial_rays(system, [0.0], wavelength_nm, incidence)
    return float(np.asarray(path_transmittance(incidence, system.indices(wavelength_nm), films, False, wavelength_nm)).reshape(-1)[0])


def pupil_transmission(system: LensSystem, films, radius_mm: float, wavelength_nm: float = D_LINE_NM) -> float:
    """Mean Fresnel transmission of the rays from sensor radius ``radius_mm`` that pass, weighted by ``cos^4`` (NaN if none passes).

    The grid is that of :func:`projected_solid_angle`, so this is the ratio of
    the irradiance with Fresnel reflection to the geometric one.
    """
    x0, x1, y0, y1 = system.pupil_box(radius_mm)
    if x1 <= x0 or y1 <= y0:
        return math.nan
    g = (np.arange(ILLUMINATION_GRID) + 0.5) / ILLUMINATION_GRID
    X, Y = np.meshgrid(x0 + (x1 - x0) * g, y0 + (y1 - y0) * g, indexing="ij")
    xs = np.full_like(X, radius_mm)
    d = np.stack([X - xs, Y, np.full_like(X, system.rear_z_mm - system.sensor_z_mm)])
    d = tuple(d / np.linalg.norm(d, axis=0))
    incidence = []
    indices = system.indices(wavelength_nm)
    with np.errstate(all="ignore"):  # rays that miss a surface run to inf/NaN; ok marks them
        _, d_out, ok = trace((xs, np.zeros_like(X), np.full_like(X, system.sensor_z_mm)), d, system.surfaces, indices, system.refracting,
                             reverse=True, incidence=incidence)
        t = path_transmittance(incidence, indices, films, True, wavelength_nm)
    w = np.where(np.asarray(ok, bool) & np.isfinite(d_out[2]), d[2] ** 4, 0.0)
    return float(np.sum(w * t) / np.sum(w)) if w.sum() > 0 else math.nan


def transmission_curve(system: LensSystem, films, samples: int = 11) -> np.ndarray:
    """(samples, 2): field angle (deg) and :func:`pupil_transmission` from the axis to the image corner (or circle)."""
    r = np.linspace(0.0, system.field_radius_mm, samples)
    theta = chief_field_at(system, D_LINE_NM, r)
    return np.stack([np.degrees(theta), [pupil_transmission(system, films, x) for x in r]], axis=-1)


def illumination_curve(system: LensSystem, samples: int = 11) -> np.ndarray:
    """(samples, 2): field angle (deg) and relative illumination from the axis to the image corner (or circle)."""
    r = np.linspace(0.0, system.field_radius_mm, samples)
    theta = chief_field_at(system, D_LINE_NM, r)
    g = np.array([projected_solid_angle(system, x) for x in r])
    return np.stack([np.degrees(theta), g / g[0]], axis=-1)


def photometry(system: LensSystem) -> dict:
    """On-axis irradiance per unit radiance (sr): traced, the camera equation and the thin-lens geometry.

    ``camera_equation`` is ``pi / (4 N_w^2)`` (the aplanatic limit the
    sensor stage uses for the other models), ``thin_lens_geometry``
    ``pi / (1 + 4 N_w^2)`` (a flat disk pupil at the paraxial exit-pupil
    distance), ``traced`` what the renderer integrates for this lens.
    """
    Nw = system.working_f_number
    return {"traced": projected_solid_angle(system, 0.0), "camera_equation": math.pi / (4 * Nw * Nw),
            "thin_lens_geometry": math.pi / (1 + 4 * Nw * Nw), "working_f_number": Nw}


def spot(system: LensSystem, field_deg: float, wavelength_nm: float = D_LINE_NM, grid: int = 128) -> np.ndarray:
    """Where the rays from the object point at ``field_deg`` land on the sensor, (N, 2) mm.

    The object point is at infinity (or at the focus distance) in the
    meridional plane, on the +x side (its image on the -x side); rays fill the pupil on a square grid, those that pass
    every aperture are kept. Coordinates are relative to the d-line chief ray.
    """
    theta = math.radians(field_deg)
    r_chief = float(radius_at_field(system, D_LINE_NM, [theta])[0])
    # a spot needs a fixed object point: rays from it through a grid over (and well beyond) the
    # paraxial entrance pupil, forwards; the apertures keep those the lens passes
    z_ep = system.entrance_pupil_z_mm
    epd = system.first_order.entrance_pupil.diameter_mm
    g = np.linspace(-1.0, 1.0, grid) * 1.5 * epd / max(math.cos(theta), 0.1)
    X, Y = np.meshgrid(g, g, indexing="ij")
    X, Y = X.ravel(), Y.ravel()
    if math.isinf(system.focus_distance_m):
        dirx, dirz = -math.sin(theta), math.cos(theta)  # from an object point at +x, like the finite case
        back = (abs(z_ep) + 1000.0) / dirz  # start well in front of the first surface
        start = (X - back * dirx, Y, np.full_like(X, z_ep - back * dirz))
        d = (np.full_like(X, dirx), np.zeros_like(X), np.full_like(X, dirz))
    else:
        L = system.focus_distance_m * 1e3
        obj = (L * math.tan(theta), 0.0, z_ep - L)
        v = (X - obj[0], Y - obj[1], z_ep - obj[2])
        n = np.sqrt(v[0] ** 2 + v[1] ** 2 + v[2] ** 2)
        start = (np.full_like(X, obj[0]), np.full_like(X, obj[1]), np.full_like(X, obj[2]))
        d = (v[0] / n, v[1] / n, v[2] / n)
    with np.errstate(all="ignore"):  # rays that miss a surface run to inf/NaN; ok marks them
        p, dd, ok = trace(start, d, system.surfaces, system.indices(wavelength_nm), system.refracting, reverse=False)
        t = (system.sensor_z_mm - p[2]) / dd[2]
        xs, ys = p[0] + t * dd[0], p[1] + t * dd[1]
    ok = np.asarray(ok, bool) & np.isfinite(xs)
    return np.stack([xs[ok] + r_chief, ys[ok]], axis=-1)


def report(system: LensSystem, coatings: str = "none") -> dict:
    """The numbers of ``render lens --json`` (DESIGN.md, "Real lenses" and "Lens, second pass").

    ``coatings``: the coating of the air-glass surfaces the prescription does
    not coat (:data:`render.camera.lens.coatings.NAMES`).
    """
    fo = system.first_order
    films = surface_films(system.prescription, coatings)
    tau = transmission_axial(system, films)
    h, v = system.fov_deg()
    return {
        "prescription": system.prescription.path, "name": system.prescription.name, "source": system.prescription.source,
        "efl_mm": fo.efl_mm, "bfl_mm": fo.bfl_mm, "f_number": system.f_number, "working_f_number": system.working_f_number,
        "entrance_pupil": {"position_mm": fo.entrance_pupil.position_mm, "diameter_mm": fo.entrance_pupil.diameter_mm},
        "exit_pupil": {"position_mm": fo.exit_pupil.position_mm, "diameter_mm": fo.exit_pupil.diameter_mm},
        "focus_distance_m": system.focus_distance_m,
        "sensor_mm": [system.width * system.pixel_pitch_mm, system.height * system.pixel_pitch_mm],
        "fov_deg": {"horizontal": h, "vertical": v, "diagonal": 2.0 * half_field_deg(system)},
        "distortion": distortion_curve(system).tolist(),
        "longitudinal_spherical_mm": longitudinal_spherical_mm(system),
        "longitudinal_colour_mm": longitudinal_colour_mm(system),
        "lateral_colour_um": lateral_colour_um(system),
        "relative_illumination": illumination_curve(system).tolist(),
        "irradiance_per_radiance_sr": photometry(system),
        "coatings": coatings,
        "transmission_axial": tau,
        # null where no ray passes (beyond a fisheye's image circle): JSON has no NaN
        "transmission": [[float(f), None if math.isnan(t) else float(t)] for f, t in transmission_curve(system, films)],
        "t_stop": system.f_number / math.sqrt(tau),
        "ghosts": ghost_report(system, films),
        "psf": psf_table(system),
    }


#: ghosts listed by ``render lens`` (the brightest)
GHOST_REPORT = 10


def ghost_report(system: LensSystem, films) -> list[dict]:
    """The brightest ghosts of a distant point (paraxial, d line; :func:`render.camera.lens.ghosts.ghost_table`).

    ``surfaces`` numbered from 1 (the first surface), as the refusals number
    them; ``energy``: the fraction of the light entering the pupil the ghost
    carries (normal incidence); ``focus_mm``: where it focuses, from the
    sensor; ``spot_diameter_mm``: its disk on the sensor on the axis;
    ``height_ratio``: its centre over the image's height (negative: across the axis).
    """
    from .ghosts import ghost_table

    return [{"surfaces": [g.pair[0] + 1, g.pair[1] + 1], "energy": g.energy, "focus_mm": None if math.isinf(g.focus_mm) else g.focus_mm,
             "spot_diameter_mm": g.spot_diameter_mm, "height_ratio": g.height_ratio}
            for g in ghost_table(system, films)[:GHOST_REPORT]]


#: the fractions of the field radius at which ``render lens`` reports the wave-optics PSF
PSF_FIELDS = (0.0, 0.5, 0.7, 0.9)


def psf_table(system: LensSystem, wavelength_nm: float = D_LINE_NM) -> list[dict]:
    """The wave-optics PSF across the field (:func:`render.camera.lens.wavefront.wavefront_psf`), one row per field.

    Each row: ``field`` (fraction of :attr:`LensSystem.field_radius_mm`,
    along the sensor's ``y``), ``field_deg`` (the chief ray's object-side
    angle), ``strehl``, ``rms_wavefront_waves`` and ``ee80_um`` (the radius
    about the centroid holding 80 % of the energy; ``null`` when the
    wavefront is too steep for the pupil grid, :attr:`WavefrontPSF.sampled`:
    then the geometric spot describes the blur better anyway); ``null``
    values where no ray reaches that field.
    """
    from .wavefront import wavefront_psf

    rows = []
    for f in PSF_FIELDS:
        r = f * system.field_radius_mm
        row = {"field": f, "field_deg": math.degrees(float(system.chief_field_angle(wavelength_nm, [r])[0]))}
        try:
            w = wavefront_psf(system, 0.0, r, wavelength_nm)
        except ValueError:  # no ray passes: beyond the image circle
            rows.append({**row, "strehl": None, "rms_wavefront_waves": None, "ee80_um": None})
            continue
        rows.append({**row, "strehl": w.strehl, "rms_wavefront_waves": w.rms_wavefront_waves,
                     "ee80_um": w.encircled_radius_mm(0.8) * 1e3 if w.sampled else None})
    return rows
