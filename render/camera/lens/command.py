"""``render lens PRESCRIPTION``: first-order data, aberrations and drawings of a lens.

The numbers are :func:`render.camera.lens.analysis.report`'s; ``--json``
prints them as one object (DESIGN.md, "Real lenses"), otherwise as a short
table. ``--out DIR`` writes ``layout.png`` (the lens with ray bundles at
three fields), ``spots.png`` (spot diagrams across the field at F, d and C),
``distortion.png``, ``illumination.png`` (relative illumination,
geometric and with the surfaces' Fresnel transmission) and ``ghosts.png``
(the paths of the three brightest ghosts). ``--coatings``
coats the air-glass surfaces the prescription does not coat.
"""

from __future__ import annotations

import io
import json
import math
from pathlib import Path

import numpy as np

from ...errors import InputError, KeyedError
from ...io.atomic import all_or_nothing, write_bytes
from . import analysis, paraxial
from .coatings import surface_films
from .read import read_prescription
from .system import D_LINE_NM, LensSystem
from .trace import trace

#: the sensor of ``render lens`` when none is given: full frame (mm)
DEFAULT_SENSOR_MM = (36.0, 24.0)
#: pixels across the long side of that sensor (only the fields and the drawings use them)
REPORT_WIDTH_PX = 600
#: ghosts the text report lists (the JSON has analysis.GHOST_REPORT)
GHOST_LINES = 5


def design_f_number(prescription) -> float:
    """The f-number of the prescription as written (its stop's semi-diameter) at infinity focus, or the fastest it reaches.

    A file's stop may be a hair wider than the other clear apertures let the
    axial beam be (rounded semi-diameters): then the fastest f-number the
    stop still sets (:func:`~render.camera.lens.paraxial.fastest_f_number`).
    """
    fo = paraxial.first_order(prescription)
    return max(fo.efl_mm / fo.entrance_pupil.diameter_mm, paraxial.fastest_f_number(prescription)[0] * (1 + 1e-9))


def lens_system(path: str, f_number: float | None, focus_distance_m: float, sensor_mm=DEFAULT_SENSOR_MM) -> LensSystem:
    prescription = read_prescription(path)
    N = design_f_number(prescription) if f_number is None else float(f_number)
    w_mm, h_mm = sensor_mm
    pitch = max(w_mm, h_mm) / REPORT_WIDTH_PX
    width, height = round(w_mm / pitch), round(h_mm / pitch)
    try:
        return LensSystem.build(prescription, N, focus_distance_m, pitch, width, height)
    except KeyedError as e:
        if e.key == "camera.lens.prescription":  # the message names the file
            raise InputError(e.message) from None
        flag = {"camera.lens.f_number": "--f-number", "camera.lens.focus_distance_m": "--focus-distance-m"}.get(e.key, e.key)
        raise InputError(f"{path}: {flag}: {e.message}") from None


def text_report(numbers: dict) -> str:
    ep, xp = numbers["entrance_pupil"], numbers["exit_pupil"]
    fov = numbers["fov_deg"]
    e = numbers["irradiance_per_radiance_sr"]
    lines = [
        f"{numbers['name']}  ({numbers['prescription']})",
        f"  source: {numbers['source']}" if numbers["source"] else "",
        f"  EFL {numbers['efl_mm']:.3f} mm   BFL {numbers['bfl_mm']:.3f} mm   f/{numbers['f_number']:.3g} "
        f"(working f/{numbers['working_f_number']:.3f} at {numbers['focus_distance_m']:g} m)",
        f"  entrance pupil {ep['diameter_mm']:.3f} mm at {ep['position_mm']:.3f} mm;  exit pupil {xp['diameter_mm']:.3f} mm at {xp['position_mm']:.3f} mm "
        "(from the first surface)",
        f"  field on {numbers['sensor_mm'][0]:g} x {numbers['sensor_mm'][1]:g} mm: {fov['horizontal']:.2f} x {fov['vertical']:.2f} deg, "
        f"diagonal {fov['diagonal']:.2f} deg",
        f"  distortion at the corner {numbers['distortion'][-1][1]:+.3f} %;  longitudinal spherical {numbers['longitudinal_spherical_mm']:+.4f} mm;  "
        f"longitudinal colour (486 to 656 nm) {numbers['longitudinal_colour_mm']:+.4f} mm;  lateral colour at 0.9 field {numbers['lateral_colour_um']:+.2f} um",
        f"  relative illumination at the corner {numbers['relative_illumination'][-1][1]:.3f} (geometric)",
        f"  Fresnel transmission at 587.56 nm (coatings {numbers['coatings']}): axial {numbers['transmission_axial']:.4f}, pupil mean "
        f"at the field's edge {_last_lit(numbers['transmission']):.4f};  T-stop T/{numbers['t_stop']:.2f} (f/{numbers['f_number']:.2f})",
        f"  on-axis irradiance per radiance: traced {e['traced']:.5f} sr;  camera equation pi/(4 Nw^2) {e['camera_equation']:.5f} sr;  "
        f"thin-lens geometry pi/(1 + 4 Nw^2) {e['thin_lens_geometry']:.5f} sr",
        "  wave-optics PSF at 587.56 nm (field: Strehl, RMS wavefront, 80 % energy radius): " + "; ".join(
            f"{r['field']:g} ({r['field_deg']:.1f} deg): {r['strehl']:.3f}, {r['rms_wavefront_waves']:.3f} waves, "
            + (f"{r['ee80_um']:.1f} um" if r["ee80_um"] is not None else "too steep to sample")
            if r["strehl"] is not None else f"{r['field']:g}: no ray" for r in numbers["psf"]),
    ]
    ghosts = numbers.get("ghosts") or []
    if ghosts:
        lines.append("  brightest ghosts of a distant point (paraxial, d line; surfaces from 1; energy at normal incidence):")
        for g in ghosts[:GHOST_LINES]:
            focus = "afocal" if g["focus_mm"] is None else f"focus {g['focus_mm']:+.1f} mm from the sensor"
            lines.append(f"    surfaces {g['surfaces'][0]:>2} and {g['surfaces'][1]:>2}: energy {g['energy']:.2e}, disk {g['spot_diameter_mm']:.2f} mm, "
                         f"{focus}, at {g['height_ratio']:+.2f} x the image height")
    return "\n".join(line for line in lines if line)


def _last_lit(curve) -> float:
    """The last value of a ``[[field, value or None], ...]`` curve that is not None (None: no ray passes there)."""
    return next(v for _, v in reversed(curve) if v is not None)


def _png(fig) -> bytes:
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    return buf.getvalue()


def layout_figure(system: LensSystem, fields=(0.0, 0.65, 0.95), rays_per_field: int = 9) -> bytes:
    """The lens's meridional section with ray bundles from three field points to the sensor."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 4))
    pres = system.prescription
    _draw_section(ax, pres)
    colours = ["tab:blue", "tab:green", "tab:red"]
    half = math.radians(analysis.half_field_deg(system))
    lead = 0.25 * system.prescription.length_mm + 5.0  # how far the object-side rays are drawn
    for f, colour in zip(fields, colours):
        # the rays that form the image of this field point: traced back from its point on the sensor
        # through its exit-pupil box (meridional section), so pupil aberration cannot hide the bundle
        r = float(analysis.radius_at_field(system, D_LINE_NM, [f * half])[0])
        x0, x1 = system.pupil_box(r)[:2]
        xr = np.linspace(x0, x1, 4 * rays_per_field)
        zs = np.full_like(xr, system.sensor_z_mm)
        d = np.stack([xr - r, np.zeros_like(xr), np.full_like(xr, system.rear_z_mm - system.sensor_z_mm)])
        d = tuple(d / np.linalg.norm(d, axis=0))
        record = []
        p, dd, ok = trace((np.full_like(xr, r), np.zeros_like(xr), zs), d, system.surfaces, system.indices(), system.refracting,
                          reverse=True, record=record)
        passed = np.flatnonzero(np.asarray(ok, bool))
        for k in passed[np.linspace(0, len(passed) - 1, min(rays_per_field, len(passed))).astype(int)] if len(passed) else []:
            ys = [r] + [q[0][k] for q in record] + [p[0][k] - lead * dd[0][k] / abs(dd[2][k])]
            zz = [system.sensor_z_mm] + [q[2][k] for q in record] + [p[2][k] - lead]
            ax.plot(zz, ys, color=colour, lw=0.6)
        ax.plot([], [], color=colour, label=f"{math.degrees(f * half):.1f} deg")
    r = system.half_diagonal_mm
    ax.plot([system.sensor_z_mm] * 2, [-r, r], color="0.3", lw=2, label="sensor")
    ax.set_aspect("equal")
    ax.set_xlabel("z (mm, from the first surface)")
    ax.set_ylabel("y (mm)")
    ax.set_title(f"{pres.name[:70]}\nf/{system.f_number:g}, focused at {system.focus_distance_m:g} m")
    ax.legend(loc="upper left", fontsize=7)
    return _png(fig)


def ghosts_figure(system: LensSystem, films, count: int = 3, rays: int = 9) -> bytes:
    """The paths of the brightest ghosts of a distant point on the axis (:func:`~render.camera.lens.analysis.ghost_report`'s first).

    One panel per ghost: the lens's section and a meridional fan of real
    rays along its path (two reflections), from the entrance pupil to the sensor.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from . import ghosts

    table = ghosts.ghost_table(system, films)[:count]
    fig, axes = plt.subplots(len(table), 1, figsize=(9, 2.6 * len(table)), squeeze=False)
    light = (0.0, 0.0, -1e7)
    steps_of = {}
    for ax, g in zip(axes[:, 0], table):
        _draw_section(ax, system.prescription)
        box = ghosts.beam_box(system, films, light, g.pair)
        if box is not None:
            qy = np.linspace(box[2], box[3], rays + 2)[1:-1]
            p, d, _ = ghosts.source_rays(light, np.zeros_like(qy), qy, ghosts.start_plane_mm(system))
            record = []
            steps_of[g.pair] = ghosts.path_steps(len(system.surfaces), g.pair)
            with np.errstate(all="ignore"):
                p, d, ok, _ = ghosts.trace_path(p, d, steps_of[g.pair], system.surfaces, system.indices(), system.refracting, films,
                                                record=record)
                _, ys, _ = ghosts.to_plane(p, d, system.sensor_z_mm)
            for k in np.flatnonzero(np.asarray(ok, bool)):
                zz = [ghosts.start_plane_mm(system) - 5.0] + [q[2][k] for q in record] + [system.sensor_z_mm]
                yy = [qy[k]] + [q[1][k] for q in record] + [ys[k]]
                ax.plot(zz, yy, color="tab:red", lw=0.6)
        ax.plot([system.sensor_z_mm] * 2, [-system.half_diagonal_mm, system.half_diagonal_mm], color="0.3", lw=2)
        ax.set_aspect("equal")
        ax.set_title(f"surfaces {g.pair[0] + 1} and {g.pair[1] + 1}: energy {g.energy:.2e}, disk {g.spot_diameter_mm:.2f} mm on the sensor",
                     fontsize=9)
    axes[-1, 0].set_xlabel("z (mm, from the first surface)")
    fig.suptitle(f"the brightest ghosts of a distant point on the axis, f/{system.f_number:g} (reflected at the second surface, then the first)",
                 fontsize=10)
    return _png(fig)


def _draw_section(ax, pres) -> None:
    """The surfaces' outlines (meridional section) and the stop."""
    for s, z in zip(pres.surfaces, pres.vertices_mm()):
        y = np.linspace(-s.semi_diameter_mm, s.semi_diameter_mm, 81)
        c = s.curvature_per_mm
        sag = c * y * y / (1 + np.sqrt(np.maximum(1 - (1 + s.conic) * c * c * y * y, 0)))
        for k, a in enumerate(s.aspheric):
            sag = sag + a * y ** (2 * k + 2)
        if s.stop:
            ax.plot([z, z], [s.semi_diameter_mm, s.semi_diameter_mm * 1.4], "k", lw=2)
            ax.plot([z, z], [-s.semi_diameter_mm, -s.semi_diameter_mm * 1.4], "k", lw=2)
        else:
            ax.plot(z + sag, y, "k", lw=1)


def spots_figure(system: LensSystem, fields=(0.0, 0.5, 0.7, 1.0)) -> bytes:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(fields), figsize=(3 * len(fields), 3.3))
    for ax, f in zip(axes, fields):
        extent = 0.0
        for wl, colour in ((analysis.F_LINE_NM, "tab:blue"), (D_LINE_NM, "tab:green"),
                           (analysis.C_LINE_NM, "tab:red")):
            pts = analysis.spot(system, f * analysis.half_field_deg(system), wl, grid=48) * 1e3
            if len(pts):
                ax.plot(pts[:, 0], pts[:, 1], ".", ms=1, color=colour, label=f"{wl:.0f} nm")
                extent = max(extent, np.abs(pts).max())
        ax.set_aspect("equal")
        lim = max(extent * 1.1, 1.0)
        ax.set_xlim(-lim, lim)
        ax.set_ylim(-lim, lim)
        ax.set_title(f"field {f:g} ({f * analysis.half_field_deg(system):.1f} deg)", fontsize=9)
        ax.set_xlabel("um")
    axes[0].set_ylabel("um")
    axes[0].legend(fontsize=6, markerscale=6)
    fig.suptitle("spot diagrams on the sensor (relative to the d-line chief ray)", fontsize=10)
    return _png(fig)


def curve_figure(curve, ylabel: str, title: str, reference=None, fresnel=None) -> bytes:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 3.5))
    curve = np.asarray(curve)
    ax.plot(curve[:, 0], curve[:, 1], "o-", ms=3, label="traced" if fresnel is None else "traced, geometric")
    if fresnel is not None:  # the same curve times the transmission relative to the axis's
        ax.plot(curve[:, 0], fresnel, "s-", ms=3, label="traced, with Fresnel")
    if reference is not None:
        ax.plot(curve[:, 0], reference(np.radians(curve[:, 0])), "--", color="0.5", label="cos^4(theta)")
    if reference is not None or fresnel is not None:
        ax.legend()
    ax.set_xlabel("field angle (deg, object side)")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    return _png(fig)


def run(prescription: str, f_number: float | None, focus_distance_m: float, as_json: bool, out: Path | None, sensor_mm=DEFAULT_SENSOR_MM,
        coatings: str = "none") -> str:
    """Everything ``render lens`` does; returns the text it prints."""
    system = lens_system(prescription, f_number, focus_distance_m, sensor_mm)
    numbers = analysis.report(system, coatings)
    ri, tr = np.asarray(numbers["relative_illumination"]), np.array(numbers["transmission"], dtype=float)  # None -> NaN: not drawn
    if out is not None:
        pictures = {
            "layout.png": layout_figure(system),
            "spots.png": spots_figure(system),
            "distortion.png": curve_figure(numbers["distortion"], "distortion (%)", "distortion against field (chief ray, d line)"),
            "ghosts.png": ghosts_figure(system, surface_films(system.prescription, coatings)),
            "illumination.png": curve_figure(numbers["relative_illumination"], "relative illumination", "relative illumination (traced, d line)",
                                             lambda t: np.cos(t) ** 4, ri[:, 1] * tr[:, 1] / tr[0, 1]),
        }
        with all_or_nothing():
            for name, data in pictures.items():
                write_bytes(out / name, data)
    return json.dumps(numbers, indent=1) if as_json else text_report(numbers)
