"""A real lens in front of a sensor: focus, exit-pupil bounds, chief rays, the OpenCV fit.

:class:`LensSystem` is everything the render kernel and the metadata need of
a ``model = "lens"`` camera, computed once in numpy (float64) with the same
trace the kernel runs (:mod:`render.camera.lens.trace`):

* **Stop and focus.** The stop's semi-diameter makes ``EFL / EPD = N``
  (:func:`~render.camera.lens.paraxial.stop_for_f_number`). The lens moves as
  a unit: the sensor sits on the paraxial image of the axial point at
  ``focus_distance_m`` in front of the entrance pupil (the camera frame's
  origin, so that the plane ``Z = focus_distance_m`` is sharp, as for the
  thin lens).
* **Sensor.** Pixel ``(u, v)`` (OpenCV, centres at integers) is the sensor
  point ``(-(u - cx) p, (v - cy) p, z_sensor)`` in lens coordinates: the lens
  inverts the image and the read-out turns it upright, so the camera's
  ``+x`` (right) and ``+y`` (down) appear at ``+u``, ``+v``.
* **Camera frame.** OpenCV axes with the origin at the entrance-pupil
  centre: ``(x, y, z)_camera = (x, -y, z_EP - z)_lens / 1000`` (metres).
* **Exit-pupil bounds** (pbrt-v4's RealisticCamera): for sensor points at
  ``NR`` radial bins, the box on the rear vertex plane that holds every ray
  reaching the scene, found by tracing grids of rays (coarse, then fine
  inside the coarse box), padded by one fine cell and taken over the blue,
  design and red ends of the spectrum. The kernel samples that box (rotated
  to the sensor point's azimuth) uniformly; a ray weighs
  ``cos^4(theta) A / d^2``, ``d`` the sensor's distance from the rear plane:
  its share of the irradiance per unit radiance (the projected solid angle
  of what the lens really passes), rendered in units of the camera
  equation's ``pi / (4 N_w^2)`` (:attr:`LensSystem.radiance_scale`).
* **Chief rays.** For sensor radii on a fine grid, the ray aimed (Newton)
  through the centre of the stop at the design wavelength: ground truth
  renders along it, and the OpenCV ``K``, ``dist`` are fitted to where
  these rays come from (:mod:`render.camera.lens.fit`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ...errors import KeyedError
from . import paraxial
from .prescription import Prescription
from .trace import TraceSurface, refracting_of, surfaces_of, trace

#: design wavelength (nm): Fraunhofer d line
D_LINE_NM = 587.56
#: wavelengths over which the exit-pupil bounds are taken (nm): the spectral renderer's range
PUPIL_WAVELENGTHS_NM = (360.0, D_LINE_NM, 830.0)
#: radial bins of the exit-pupil bounds (pbrt uses 64)
PUPIL_BINS = 64
#: grid of rays per bin: the coarse pass (design wavelength) and the fine one (every wavelength)
PUPIL_GRID_COARSE = 32
PUPIL_GRID = 48
#: the coarse pass zooms in until the beam spans this many of its cells each way (at most PUPIL_ZOOMS times):
#: a small stop's beam may be thinner than a cell of the first search over the whole rear element
PUPIL_CELLS_ACROSS = 8
PUPIL_ZOOMS = 8
#: sensor radii per bin at which the bounds are traced (its ends and middle)
PUPIL_RADII_PER_BIN = 3
#: entries of the chief-ray table over [0, r_max]
CHIEF_SAMPLES = 513


#: lens systems kept by :meth:`LensSystem.build`
CACHE_SIZE = 16
_CACHE: dict = {}


def indices_at(prescription: Prescription, wavelength_nm: float) -> list[float]:
    """The refractive index of every medium (air first, then after each surface) at one wavelength."""
    out = [1.0]
    for s in prescription.surfaces:
        out.append(1.0 if s.medium is None else float(np.asarray(s.medium.index(wavelength_nm))))
    return out


@dataclass(frozen=True)
class IndexTable:
    """Refractive indices tabulated for the render kernel, which interpolates linearly.

    Attributes
    ----------
    start_nm, step_nm : float
        Wavelength of column 0 and the spacing.
    indices : (media, K) ndarray
        One row per medium (air first, then after each surface), from the
        glass's catalogue formula.
    """

    start_nm: float
    step_nm: float
    indices: np.ndarray


#: the index table's range and step (nm): the spectral variant's wavelengths; linear
#: interpolation at 1 nm errs by < 1e-7 in n (n'' ~ 1e-6 nm^-2 in the blue)
TABLE_RANGE_NM = (360.0, 830.0)
TABLE_STEP_NM = 1.0


def _unit(x, y, z):
    n = np.sqrt(x * x + y * y + z * z)
    return x / n, y / n, z / n


@dataclass(frozen=True, eq=False)
class LensSystem:
    """A prescription set to an f-number and focus, in front of a sensor.

    Attributes
    ----------
    prescription : Prescription
        With the stop's semi-diameter set for ``f_number``.
    f_number : float
        ``EFL / entrance-pupil diameter`` (infinity focus).
    focus_distance_m : float
        From the entrance pupil to the plane in focus.
    pixel_pitch_mm : float
    width, height : int
        Pixels.
    cx, cy : float
        Where the optical axis meets the sensor (pixels).
    """

    prescription: Prescription
    f_number: float
    focus_distance_m: float
    pixel_pitch_mm: float
    width: int
    height: int
    cx: float
    cy: float

    # ------------------------------------------------------------ construction
    @classmethod
    def build(cls, prescription: Prescription, f_number: float, focus_distance_m: float, pixel_pitch_mm: float,
              width: int, height: int, cx: float | None = None, cy: float | None = None) -> "LensSystem":
        """Set the stop and check the focus; raises :class:`KeyedError` (``camera.lens.*``) when impossible.

        Systems of a prescription file are kept (the last :data:`CACHE_SIZE`):
        a config validated again, or a dataset's frames with the same lens
        settings, reuse the pupil and chief-ray tables instead of tracing them anew.
        """
        key = (prescription.path, prescription.sha256, float(f_number), float(focus_distance_m), float(pixel_pitch_mm),
               int(width), int(height), cx, cy)
        if prescription.sha256 and key in _CACHE:
            return _CACHE[key]
        stopped = paraxial.stop_for_f_number(prescription, f_number)  # KeyedError camera.lens.f_number
        system = cls(stopped, float(f_number), float(focus_distance_m), float(pixel_pitch_mm), int(width), int(height),
                     (width - 1) / 2.0 if cx is None else float(cx), (height - 1) / 2.0 if cy is None else float(cy))
        system.sensor_z_mm  # noqa: B018 - raises for a focus the lens cannot reach
        x0, x1, y0, y1 = system.pupil_bounds[0]
        if not (x1 > x0 and y1 > y0):  # e.g. a thickness left out: every ray misses a surface or an aperture
            raise KeyedError("camera.lens.prescription", f"{prescription.path or prescription.name}: no ray gets through every "
                             "clear aperture to the centre of the sensor: this lens forms no image")
        if prescription.sha256:
            if len(_CACHE) >= CACHE_SIZE:
                _CACHE.pop(next(iter(_CACHE)))
            _CACHE[key] = system
        return system

    @cached_property
    def first_order(self):
        """:class:`~render.camera.lens.paraxial.FirstOrder` at the d line, focused at infinity."""
        return paraxial.first_order(self.prescription, D_LINE_NM)

    @cached_property
    def surfaces(self) -> list[TraceSurface]:
        return surfaces_of(self.prescription)

    @cached_property
    def unstopped_surfaces(self) -> list[TraceSurface]:
        """The surfaces with no clear aperture (chief rays: a vignetted chief ray still labels its pixel)."""
        return [TraceSurface(s.z_mm, s.curvature_per_mm, s.conic, s.aspheric, math.inf) for s in self.surfaces]

    @cached_property
    def refracting(self) -> list[bool]:
        return refracting_of(self.prescription)

    @cached_property
    def entrance_pupil_z_mm(self) -> float:
        """Entrance-pupil centre on the axis (lens coordinates, mm): the camera frame's origin."""
        return float(self.first_order.entrance_pupil.position_mm)

    @cached_property
    def object_distance_mm(self) -> float:
        """From the first vertex to the plane in focus (``inf`` for focus at infinity)."""
        return self.focus_distance_m * 1e3 - self.entrance_pupil_z_mm

    @cached_property
    def sensor_z_mm(self) -> float:
        """The sensor plane (lens coordinates, mm): the paraxial image of the plane in focus."""
        length = self.prescription.length_mm
        if self.object_distance_mm <= 0.0:
            raise KeyedError("camera.lens.focus_distance_m", f"{self.focus_distance_m} m is inside the lens (the entrance pupil is "
                             f"{self.entrance_pupil_z_mm:.1f} mm behind the first surface)")
        image = paraxial.image_distance_mm(self.prescription, self.object_distance_mm)
        if not math.isfinite(image) or image <= 0.0:
            raise KeyedError("camera.lens.focus_distance_m", f"{self.focus_distance_m} m is closer than the lens can focus "
                             f"(its image would be virtual): focus beyond the front focal point")
        return length + image

    @property
    def rear_z_mm(self) -> float:
        """The plane the exit-pupil bounds lie on: the last surface's vertex."""
        return self.prescription.length_mm

    @property
    def rear_distance_mm(self) -> float:
        """From the rear plane to the sensor (``d`` of the ray weight)."""
        return self.sensor_z_mm - self.rear_z_mm

    @cached_property
    def r_max_mm(self) -> float:
        """Largest sensor radius of a pixel (the image corners, half a pixel beyond)."""
        du = max(self.cx + 0.5, self.width - 0.5 - self.cx)
        dv = max(self.cy + 0.5, self.height - 0.5 - self.cy)
        return math.hypot(du, dv) * self.pixel_pitch_mm * (1.0 + 1e-6)

    # ------------------------------------------------------------ rays
    def indices(self, wavelength_nm: float = D_LINE_NM) -> list[float]:
        return indices_at(self.prescription, wavelength_nm)

    def index_table(self) -> IndexTable:
        """Every medium's index over the spectral range, for the kernel (:class:`IndexTable`)."""
        wavelengths = np.arange(TABLE_RANGE_NM[0], TABLE_RANGE_NM[1] + TABLE_STEP_NM / 2, TABLE_STEP_NM)
        rows = [np.ones_like(wavelengths)]
        for s in self.prescription.surfaces:
            rows.append(np.ones_like(wavelengths) if s.medium is None else np.asarray(s.medium.index(wavelengths), float))
        return IndexTable(TABLE_RANGE_NM[0], TABLE_STEP_NM, np.stack(rows))

    def sensor_points(self, u, v):
        """Lens-coordinate sensor points (mm) of pixel coordinates."""
        u, v = np.asarray(u, float), np.asarray(v, float)
        return -(u - self.cx) * self.pixel_pitch_mm, (v - self.cy) * self.pixel_pitch_mm

    def trace_from_sensor(self, xs, ys, xr, yr, wavelength_nm: float = D_LINE_NM, apertures: bool = True):
        """Rays from sensor points ``(xs, ys)`` towards rear-plane points ``(xr, yr)``, traced to object space.

        Returns
        -------
        p, d : tuple of 3 arrays
            On the first surface, and the object-space direction (lens coordinates).
        ok : bool array
        cos_theta : array
            Of the sensor ray with the axis.
        """
        xs, ys, xr, yr = np.broadcast_arrays(*(np.asarray(a, float) for a in (xs, ys, xr, yr)))
        zs = np.full_like(xs, self.sensor_z_mm)
        d = _unit(xr - xs, yr - ys, np.full_like(xs, self.rear_z_mm - self.sensor_z_mm))
        surfaces = self.surfaces if apertures else self.unstopped_surfaces
        with np.errstate(all="ignore"):  # rays that miss a surface run to inf/NaN; ok marks them
            p, d_out, ok = trace((xs, ys, zs), d, surfaces, self.indices(wavelength_nm), self.refracting, reverse=True)
        return p, d_out, np.asarray(ok, bool) & np.isfinite(d_out[2]), -d[2]

    def to_camera(self, p, d):
        """Lens-coordinate rays (mm) to the camera frame (m, OpenCV, origin at the entrance pupil)."""
        origin = np.stack([p[0], -p[1], self.entrance_pupil_z_mm - p[2]], axis=-1) * 1e-3
        direction = np.stack([d[0], -d[1], -d[2]], axis=-1)
        return origin, direction

    # ------------------------------------------------------------ exit pupil
    @cached_property
    def pupil_bounds(self) -> np.ndarray:
        """(PUPIL_BINS, 4) float64: ``(x0, x1, y0, y1)`` on the rear plane (mm) per radial bin.

        Bin ``j`` covers sensor radii ``[j, j + 1) r_max / PUPIL_BINS``; ``x``
        is along the sensor point's radius, ``y`` across it. An empty bin (no
        ray passes) is the zero box.
        """
        out = np.zeros((PUPIL_BINS, 4))
        edges = np.linspace(0.0, self.r_max_mm, PUPIL_BINS + 1)
        for j in range(PUPIL_BINS):
            radii = np.linspace(edges[j], edges[j + 1], PUPIL_RADII_PER_BIN)
            # coarse, at the design wavelength only: where the beam is; then fine over it at every wavelength
            coarse = self._beam(radii)
            if coarse is None:
                continue
            box, cell = coarse
            # a convex beam reaches at most one coarse cell beyond the coarse rays that pass
            fine = self._bound((box[0] - cell[0], box[1] + cell[0], box[2] - cell[1], box[3] + cell[1]), radii, PUPIL_GRID, PUPIL_WAVELENGTHS_NM)
            fine = box if fine is None else fine
            pad = max(fine[1] - fine[0], fine[3] - fine[2]) / PUPIL_GRID
            out[j] = (fine[0] - pad, fine[1] + pad, fine[2] - pad, fine[3] + pad)
        return out

    def _beam(self, radii):
        """The coarse pass of :attr:`pupil_bounds`: ``(box, (cell_x, cell_y))`` of the d-line beam from sensor radii ``radii``, or ``None``.

        A grid over the whole rear element first; while the beam spans fewer
        than :data:`PUPIL_CELLS_ACROSS` cells, the grid zooms onto it (the
        box found, one cell wider each way). A beam thinner than the first
        grid's cells (a small stop) is looked for around the chief ray, over
        four times the paraxial cone from the sensor point to the exit pupil.
        """
        R = 1.5 * self.prescription.surfaces[-1].semi_diameter_mm
        search = (-R, R, -R, R)
        box = self._bound(search, radii, PUPIL_GRID_COARSE, (D_LINE_NM,))
        if box is None:
            search = self._cone_around_chief_ray(radii)
            box = None if search is None else self._bound(search, radii, PUPIL_GRID_COARSE, (D_LINE_NM,))
        for _ in range(PUPIL_ZOOMS + 1):
            if box is None:
                return None
            cell = ((search[1] - search[0]) / PUPIL_GRID_COARSE, (search[3] - search[2]) / PUPIL_GRID_COARSE)
            if min((box[1] - box[0]) / cell[0], (box[3] - box[2]) / cell[1]) >= PUPIL_CELLS_ACROSS:
                break
            search = (box[0] - cell[0], box[1] + cell[0], box[2] - cell[1], box[3] + cell[1])
            box = self._bound(search, radii, PUPIL_GRID_COARSE, (D_LINE_NM,)) or box
        return box, cell

    def _cone_around_chief_ray(self, radii):
        """Rear-plane box around the chief ray of the middle radius, four paraxial beam widths wide; ``None`` if it misses."""
        r = float(radii[len(radii) // 2])
        aim = float(self.chief_aim_at(D_LINE_NM, [r])[0])
        xp = self.first_order.exit_pupil
        lever = abs(self.sensor_z_mm - float(xp.position_mm))
        if not (math.isfinite(aim) and math.isfinite(lever) and lever > 0.0):
            return None
        width = xp.diameter_mm * self.rear_distance_mm / lever + abs(radii[-1] - radii[0])
        return (aim - 2.0 * width, aim + 2.0 * width, -2.0 * width, 2.0 * width)

    def pupil_box(self, radius_mm: float) -> tuple[float, float, float, float]:
        """``(x0, x1, y0, y1)`` of the exit-pupil bin holding sensor radius ``radius_mm`` (:attr:`pupil_bounds`)."""
        j = min(int(radius_mm / self.r_max_mm * PUPIL_BINS), PUPIL_BINS - 1)
        return tuple(float(v) for v in self.pupil_bounds[j])

    def _bound(self, box, radii, grid, wavelengths_nm):
        """Bounding box on the rear plane of the rays from sensor points ``(r, 0)`` through a ``grid``-square grid over ``box`` that pass."""
        g = (np.arange(grid) + 0.5) / grid
        xr = box[0] + (box[1] - box[0]) * g
        yr = box[2] + (box[3] - box[2]) * g
        X, Y, Rs = np.meshgrid(xr, yr, radii, indexing="ij")
        passed = np.zeros(X.shape, bool)
        for wavelength in wavelengths_nm:
            _, _, ok, _ = self.trace_from_sensor(Rs, 0.0, X, Y, wavelength)
            passed |= ok
        if not passed.any():
            return None
        half = 0.5 * (box[1] - box[0]) / grid, 0.5 * (box[3] - box[2]) / grid
        xs, ys = X[passed], Y[passed]
        return (xs.min() - half[0], xs.max() + half[0], ys.min() - half[1], ys.max() + half[1])

    @cached_property
    def half_diagonal_mm(self) -> float:
        """Sensor radius of the image corner farthest from the axis (pixel edges)."""
        du = max(self.cx + 0.5, self.width - 0.5 - self.cx)
        dv = max(self.cy + 0.5, self.height - 0.5 - self.cy)
        return math.hypot(du, dv) * self.pixel_pitch_mm

    @cached_property
    def image_circle_mm(self) -> float:
        """Largest sensor radius that any ray from the scene reaches (outer edge of the last exit-pupil bin with rays).

        A fisheye's image circle; for a lens that covers its sensor, ``r_max_mm``.
        """
        filled = np.flatnonzero((self.pupil_bounds[:, 1] > self.pupil_bounds[:, 0]) & (self.pupil_bounds[:, 3] > self.pupil_bounds[:, 2]))
        if len(filled) == 0:
            return 0.0
        return min((filled[-1] + 1) / len(self.pupil_bounds) * self.r_max_mm, self.r_max_mm)

    @property
    def field_radius_mm(self) -> float:
        """The sensor radius the analyses run to: the image corner, or the image circle when that is smaller."""
        return min(self.half_diagonal_mm, self.image_circle_mm)

    @cached_property
    def working_f_number(self) -> float:
        """``1 / (2 n' u')`` of the paraxial marginal ray from the plane in focus (d line)."""
        return float(paraxial.first_order(self.prescription, D_LINE_NM, self.object_distance_mm).working_f_number)

    @property
    def radiance_scale(self) -> float:
        """``4 N_w^2 / pi``: a ray's weight is its projected solid angle in units of the camera equation's on-axis one.

        So a rendered value is the radiance an aplanatic lens of the same
        working f-number would need for the same irradiance: the sensor
        stage's camera equation ``pi T / (4 N_w^2)`` turns it into the traced
        irradiance exactly, and without a sensor the image keeps radiance's
        scale (with the lens's own fall-off).
        """
        return 4.0 * self.working_f_number ** 2 / math.pi

    def fov_deg(self) -> tuple[float, float]:
        """Horizontal and vertical field of view across the pixel edges, or the image circle (degrees, object side, chief rays)."""
        p, circle = self.pixel_pitch_mm, self.image_circle_mm  # a fisheye's circle may end inside the sensor
        h = self.chief_field_angle(D_LINE_NM, np.minimum([(self.cx + 0.5) * p, (self.width - 0.5 - self.cx) * p], circle))
        v = self.chief_field_angle(D_LINE_NM, np.minimum([(self.cy + 0.5) * p, (self.height - 0.5 - self.cy) * p], circle))
        return math.degrees(h.sum()), math.degrees(v.sum())

    def chief_field_angle(self, wavelength_nm: float, radii_mm) -> np.ndarray:
        """Object-side field angle (rad) of the chief ray reaching sensor radii ``radii_mm`` at one wavelength."""
        r = np.asarray(radii_mm, float)
        aim = self.chief_aim_at(wavelength_nm, r)
        _, d, _, _ = self.trace_from_sensor(r, 0.0, aim, 0.0, wavelength_nm, apertures=False)
        return np.arctan2(np.abs(d[0]), -d[2])

    # ------------------------------------------------------------ chief rays
    @cached_property
    def chief_aim(self) -> np.ndarray:
        """(CHIEF_SAMPLES,) rear-plane radius (mm) that a sensor point at radius ``r`` aims at through the stop centre.

        ``r`` runs over ``linspace(0, r_max_mm, CHIEF_SAMPLES)``; solved by
        Newton on the ray's height at the stop (design wavelength, apertures
        ignored: a vignetted chief ray still defines the pixel's geometry).
        """
        return self.chief_aim_at(D_LINE_NM, np.linspace(0.0, self.r_max_mm, CHIEF_SAMPLES))

    def chief_aim_at(self, wavelength_nm: float, radii_mm) -> np.ndarray:
        """Rear-plane radius (mm) the chief ray from each sensor radius aims at, at one wavelength (see :attr:`chief_aim`)."""
        r = np.asarray(radii_mm, float)
        stop = self.prescription.stop_index
        z_xp = float(self.first_order.exit_pupil.position_mm)
        zs, zr = self.sensor_z_mm, self.rear_z_mm
        aim = r * (zr - z_xp) / (zs - z_xp) if math.isfinite(z_xp) and abs(zs - z_xp) > 1e-9 else np.zeros_like(r)
        h = 1e-6 * max(self.prescription.surfaces[-1].semi_diameter_mm, 1.0)
        indices = self.indices(wavelength_nm)
        for _ in range(30):
            f0 = self._height_at_stop(r, aim, stop, indices)
            f1 = self._height_at_stop(r, aim + h, stop, indices)
            with np.errstate(divide="ignore", invalid="ignore"):  # rays that miss (NaN) or a flat secant take no step
                step = np.where(np.abs(f1 - f0) > 0, f0 * h / (f1 - f0), 0.0)
            aim = aim - np.nan_to_num(step)
            if np.nanmax(np.abs(f0)) < 1e-10:
                break
        return aim

    def _height_at_stop(self, r, aim, stop, indices):
        zs = np.full_like(r, self.sensor_z_mm)
        d = _unit(aim - r, np.zeros_like(r), np.full_like(r, self.rear_z_mm - self.sensor_z_mm))
        surfaces = self.unstopped_surfaces
        with np.errstate(all="ignore"):
            p, _, _ = trace((r, np.zeros_like(r), zs), d, surfaces[stop:], indices[stop:], self.refracting[stop:], reverse=True)
        return p[0]

    def chief_rays(self, u, v):
        """The chief ray of pixel coordinates, in the camera frame.

        Returns
        -------
        origin : (..., 3) ndarray
            On the first surface (m).
        direction : (..., 3) ndarray
            Unit.
        """
        xs, ys = self.sensor_points(u, v)
        r = np.hypot(xs, ys)
        a = np.interp(r, np.linspace(0.0, self.r_max_mm, CHIEF_SAMPLES), self.chief_aim)
        c = np.where(r > 0, xs / np.where(r > 0, r, 1.0), 1.0)
        s = np.where(r > 0, ys / np.where(r > 0, r, 1.0), 0.0)
        p, d, _, _ = self.trace_from_sensor(xs, ys, a * c, a * s, apertures=False)
        return self.to_camera(p, d)

    @cached_property
    def chief_field(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per chief-ray table entry: sensor radius (mm), object-side field angle (rad) and axis crossing Z (m, camera frame).

        The object-space chief ray of sensor radius ``r`` is the line at
        angle ``theta(r)`` to the axis through the axial point ``Z0(r)``
        (the entrance-pupil centre for a lens without pupil aberration).
        """
        r = np.linspace(0.0, self.r_max_mm, CHIEF_SAMPLES)
        origin, direction = self.chief_rays(self.cx - r / self.pixel_pitch_mm, np.full_like(r, self.cy))
        rho = np.hypot(direction[:, 0], direction[:, 1])
        theta = np.arctan2(rho, direction[:, 2])
        h0 = np.hypot(origin[:, 0], origin[:, 1])
        z0 = origin[:, 2] - np.where(rho > 0, h0 * direction[:, 2] / np.where(rho > 0, rho, 1.0), 0.0)
        z0[0] = z0[1] if len(z0) > 1 else 0.0  # the axial ray crosses everywhere: continue the curve
        return r, theta, z0

    def project(self, points_cam) -> np.ndarray:
        """Pixel coordinates of camera-frame points (m) through the chief-ray mapping, (N, 2).

        A point at ``(X, Y, Z)`` lies on the chief ray of sensor radius ``r``
        where ``tan(theta(r)) (Z - Z0(r)) = hypot(X, Y)``; ``r`` is found by
        bisection over the table (the mapping is monotonic over the image).
        NaN for points behind the lens or beyond the table's field.
        """
        P = np.asarray(points_cam, float).reshape(-1, 3)
        r_tab, theta, z0 = self.chief_field
        rho = np.hypot(P[:, 0], P[:, 1])
        lo, hi = np.zeros(len(P)), np.full(len(P), len(r_tab) - 1.0)

        def height(idx):
            t = np.interp(idx, np.arange(len(r_tab)), theta)
            z = np.interp(idx, np.arange(len(r_tab)), z0)
            return np.tan(t) * (P[:, 2] - z)

        inside = (P[:, 2] > z0.max()) & (height(hi) >= rho)
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            below = height(mid) < rho
            lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
        r = np.interp(0.5 * (lo + hi), np.arange(len(r_tab)), r_tab)
        c = np.where(rho > 0, P[:, 0] / np.where(rho > 0, rho, 1.0), 1.0)
        s = np.where(rho > 0, P[:, 1] / np.where(rho > 0, rho, 1.0), 0.0)
        uv = np.stack([self.cx + r * c / self.pixel_pitch_mm, self.cy + r * s / self.pixel_pitch_mm], axis=-1)
        uv[~inside] = np.nan
        return uv
