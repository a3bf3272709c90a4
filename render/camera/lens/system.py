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

import contextlib
import contextvars
import math
from dataclasses import dataclass
from functools import cached_property
from typing import Callable

import numpy as np

from ...errors import KeyedError
from . import paraxial
from .fit import OpenCVFit, fit_opencv
from .prescription import Prescription
from .trace import TraceSurface, passes, refracting_of, surfaces_of, trace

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
#: the search's grids are traced from their edges inwards, this many lines a side at a time (numpy's ray test;
#: another may take wider bands, :func:`ray_test`: the boxes are the whole grid's whatever the band)
PUPIL_BAND = 2
#: bins the image circle's search takes at a time, from the edge of the field inwards
IMAGE_CIRCLE_BINS = 8
#: entries of the chief-ray table over [0, r_max]
CHIEF_SAMPLES = 513


#: lens systems kept by :meth:`LensSystem.build`
CACHE_SIZE = 16
_CACHE: dict = {}


#: the exit-pupil search's ray test and band (:func:`ray_test`); ``None``: numpy's :func:`sensor_rays_pass`
_RAY_TEST: contextvars.ContextVar = contextvars.ContextVar("lens_ray_test", default=None)


@contextlib.contextmanager
def ray_test(passes_fn: Callable, band: int):
    """Within the block, the exit-pupil search tests its rays with ``passes_fn``, ``band`` grid lines a side at a time.

    ``passes_fn`` takes and returns what :func:`sensor_rays_pass` does and
    must give the same answer ray by ray; the render engine passes a
    compiled one (:mod:`render.engine.pupil_search`: this package imports no
    Dr.Jit). The boxes do not depend on either choice: the grids' extreme
    lines that pass are found whatever the band (the search's definition,
    :meth:`LensSystem._bounds`), only what the search costs.
    """
    token = _RAY_TEST.set((passes_fn, int(band)))
    try:
        yield
    finally:
        _RAY_TEST.reset(token)


def sensor_rays_pass(xs, xr, yr, sensor_z_mm: float, rear_z_mm: float, surfaces, indices, refracting) -> np.ndarray:
    """Whether the rays from sensor points ``(xs, 0, sensor_z_mm)`` towards rear-plane points ``(xr, yr, rear_z_mm)`` pass.

    The exit-pupil search's ray test (numpy; :func:`ray_test` may put a
    compiled one with the same answers in its place). Arrays broadcast;
    lens coordinates (mm); :func:`~render.camera.lens.trace.passes` of the
    rays traced in reverse through ``surfaces``.
    """
    zs = np.full_like(xs, sensor_z_mm)
    d = _unit(xr - xs, yr - 0.0, np.full_like(xs, rear_z_mm - sensor_z_mm))
    with np.errstate(all="ignore"):  # rays that miss a surface run to inf/NaN and are dropped
        return passes((xs, np.zeros_like(xs), zs), d, surfaces, indices, refracting, reverse=True)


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
        # the centre's bin, searched with the last one, which the image circle (and so the fit) asks for next
        x0, x1, y0, y1 = system.pupil_rows([0, PUPIL_BINS - 1])[0]
        if not (x1 > x0 and y1 > y0):  # e.g. a thickness left out: every ray misses a surface or an aperture
            raise KeyedError("camera.lens.prescription", f"{prescription.path or prescription.name}: no ray gets through every "
                             "clear aperture to the centre of the sensor: this lens forms no image")
        if prescription.sha256:
            if len(_CACHE) >= CACHE_SIZE:
                _CACHE.pop(next(iter(_CACHE)))
            _CACHE[key] = system
        return system

    @cached_property
    def opencv_fit(self) -> OpenCVFit:
        """The OpenCV camera of this lens (:func:`~render.camera.lens.fit.fit_opencv`), fitted once per system."""
        return fit_opencv(self)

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
        ray passes) is the zero box. (:meth:`pupil_rows` gives some bins only.)
        """
        return self.pupil_rows(range(PUPIL_BINS))

    @cached_property
    def _pupil_rows(self) -> dict:
        return {}

    def pupil_rows(self, bins) -> np.ndarray:
        """Rows ``bins`` of :attr:`pupil_bounds`, (len(bins), 4), searching only the bins not searched yet.

        A bin's box does not depend on which others are searched with it, so
        the checks of a config (the centre of the sensor, the image circle)
        search two bins instead of all.
        """
        bins = [int(j) for j in bins]
        missing = [j for j in bins if j not in self._pupil_rows]
        if missing:
            self._pupil_rows.update(zip(missing, self._search_bins(np.array(missing))))
        return np.array([self._pupil_rows[j] for j in bins]).reshape(len(bins), 4)

    def _search_bins(self, bins: np.ndarray) -> np.ndarray:
        """The exit-pupil boxes of radial bins ``bins``: every bin's search runs at once, one batch of rays per step."""
        edges = np.linspace(0.0, self.r_max_mm, PUPIL_BINS + 1)
        radii = np.stack([np.linspace(edges[j], edges[j + 1], PUPIL_RADII_PER_BIN) for j in bins])
        # coarse, at the design wavelength only: where the beam is; then fine over it at every wavelength
        box, cell = self._beams(radii)
        out = np.zeros((len(bins), 4))
        lit = ~np.isnan(box[:, 0])
        if not lit.any():
            return out
        box, cell = box[lit], cell[lit]
        # a convex beam reaches at most one coarse cell beyond the coarse rays that pass
        search = np.stack([box[:, 0] - cell[:, 0], box[:, 1] + cell[:, 0], box[:, 2] - cell[:, 1], box[:, 3] + cell[:, 1]], axis=1)
        fine = self._bounds(search, radii[lit], PUPIL_GRID, PUPIL_WAVELENGTHS_NM)
        fine = np.where(np.isnan(fine[:, :1]), box, fine)
        pad = np.maximum(fine[:, 1] - fine[:, 0], fine[:, 3] - fine[:, 2]) / PUPIL_GRID
        out[lit] = np.stack([fine[:, 0] - pad, fine[:, 1] + pad, fine[:, 2] - pad, fine[:, 3] + pad], axis=1)
        return out

    def _beams(self, radii):
        """The coarse pass of :attr:`pupil_bounds`: per bin (rows of ``radii``) the box of the d-line beam and its grid's cell.

        Returns ``(box, cell)``, (bins, 4) and (bins, 2); NaN rows for a bin
        no ray passes. A grid over the whole rear element first; while the
        beam spans fewer than :data:`PUPIL_CELLS_ACROSS` cells, the grid
        zooms onto it (the box found, one cell wider each way). A beam
        thinner than the first grid's cells (a small stop) is looked for
        around the chief ray, over four times the paraxial cone from the
        sensor point to the exit pupil.
        """
        bins = len(radii)
        R = 1.5 * self.prescription.surfaces[-1].semi_diameter_mm
        search = np.tile([-R, R, -R, R], (bins, 1))
        box = self._bounds(search, radii, PUPIL_GRID_COARSE, (D_LINE_NM,))
        # a bin the first grid missed: around its chief ray (each aimed on its own: Newton stops when its whole batch has converged)
        missed = [(j, self._cone_around_chief_ray(radii[j])) for j in np.flatnonzero(np.isnan(box[:, 0]))]
        missed = [(j, cone) for j, cone in missed if cone is not None]
        if missed:
            rows = np.array([j for j, _ in missed])
            search[rows] = [cone for _, cone in missed]
            box[rows] = self._bounds(search[rows], radii[rows], PUPIL_GRID_COARSE, (D_LINE_NM,))
        cell = np.full((bins, 2), np.nan)
        active = ~np.isnan(box[:, 0])
        for _ in range(PUPIL_ZOOMS + 1):
            if not active.any():
                break
            a = np.flatnonzero(active)
            cell[a] = np.stack([(search[a, 1] - search[a, 0]) / PUPIL_GRID_COARSE, (search[a, 3] - search[a, 2]) / PUPIL_GRID_COARSE], axis=1)
            across = np.minimum((box[a, 1] - box[a, 0]) / cell[a, 0], (box[a, 3] - box[a, 2]) / cell[a, 1])
            active[a[across >= PUPIL_CELLS_ACROSS]] = False
            a = a[across < PUPIL_CELLS_ACROSS]
            if len(a) == 0:
                break
            search[a] = np.stack([box[a, 0] - cell[a, 0], box[a, 1] + cell[a, 0], box[a, 2] - cell[a, 1], box[a, 3] + cell[a, 1]], axis=1)
            zoomed = self._bounds(search[a], radii[a], PUPIL_GRID_COARSE, (D_LINE_NM,))
            found = ~np.isnan(zoomed[:, 0])
            box[a[found]] = zoomed[found]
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

    def _bounds(self, boxes, radii, grid, wavelengths_nm):
        """Per row: the bounding box on the rear plane of the rays from sensor points ``(r, 0)`` that pass.

        Row ``b``'s rays go from the sensor radii ``radii[b]`` through a
        ``grid``-square grid of cell centres over ``boxes[b]`` (``x0, x1, y0,
        y1``); the box holds those that pass at any of ``wavelengths_nm``,
        widened by half a cell. (rows, 4); a NaN row where none passes.

        Only the extreme columns and rows decide the box, so the grid is
        traced from its edges inwards, :data:`PUPIL_BAND` lines a side at a
        time, until each side has met a ray that passes: the box is the one
        of the whole grid (every line outside the first that passes has been
        traced), and the rays inside the beam are never traced. A ray that
        passed at one wavelength is not traced at the next.
        """
        rows, k = len(boxes), radii.shape[1]
        g = (np.arange(grid) + 0.5) / grid
        xr = boxes[:, 0:1] + (boxes[:, 1:2] - boxes[:, 0:1]) * g
        yr = boxes[:, 2:3] + (boxes[:, 3:4] - boxes[:, 2:3]) * g
        shape = (rows, grid, grid)
        X = np.broadcast_to(xr[:, :, None], shape)
        Y = np.broadcast_to(yr[:, None, :], shape)
        R = np.broadcast_to(radii[:, None, None, :], shape + (k,))
        traced, passed = np.zeros(shape, bool), np.zeros(shape, bool)
        depth = np.zeros((rows, 4), int)  # lines traced from each side: x low, x high, y low, y high
        found = np.zeros((rows, 4), bool)
        line = np.arange(grid)
        band = PUPIL_BAND if _RAY_TEST.get() is None else _RAY_TEST.get()[1]
        wavelengths = []
        for wavelength in wavelengths_nm:  # a medium without dispersion: the same rays again
            if self.indices(wavelength) not in wavelengths:
                wavelengths.append(self.indices(wavelength))
        while True:
            more = ~found & (depth < grid)
            if not more.any():
                break
            depth = np.where(more, np.minimum(depth + band, grid), depth)
            near = [line[None, :] < depth[:, 0:1], line[None, :] >= grid - depth[:, 1:2],
                    line[None, :] < depth[:, 2:3], line[None, :] >= grid - depth[:, 3:4]]
            want = (near[0] | near[1])[:, :, None] | (near[2] | near[3])[:, None, :]
            todo = want & ~traced
            # a grid point whose ray from one of the sensor radii passed at one wavelength is in the box: the next need not trace it
            for indices in wavelengths:
                t = todo & ~passed
                passed[t] |= self._passes(R[t], X[t][:, None], Y[t][:, None], indices).any(axis=1)
            traced |= todo
            column, row = passed.any(axis=2), passed.any(axis=1)
            found = np.stack([(column & near[0]).any(axis=1), (column & near[1]).any(axis=1),
                              (row & near[2]).any(axis=1), (row & near[3]).any(axis=1)], axis=1)
        half = np.stack([0.5 * (boxes[:, 1] - boxes[:, 0]) / grid, 0.5 * (boxes[:, 3] - boxes[:, 2]) / grid], axis=1)
        lows = [np.where(passed, A, np.inf).min(axis=(1, 2)) for A in (X, Y)]
        highs = [np.where(passed, A, -np.inf).max(axis=(1, 2)) for A in (X, Y)]
        out = np.stack([lows[0] - half[:, 0], highs[0] + half[:, 0], lows[1] - half[:, 1], highs[1] + half[:, 1]], axis=1)
        out[~passed.any(axis=(1, 2))] = np.nan
        return out

    def _passes(self, xs, xr, yr, indices):
        """Whether the rays from sensor points ``(xs, 0)`` towards rear-plane points ``(xr, yr)`` pass (:meth:`trace_from_sensor`'s ``ok``)."""
        test = sensor_rays_pass if _RAY_TEST.get() is None else _RAY_TEST.get()[0]
        return test(xs, xr, yr, self.sensor_z_mm, self.rear_z_mm, self.surfaces, indices, self.refracting)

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
        # from the edge inwards: the last bin alone (a lens that covers its sensor), then a few at a time
        hi = PUPIL_BINS
        while hi > 0:
            lo = hi - 1 if hi == PUPIL_BINS else max(hi - IMAGE_CIRCLE_BINS, 0)
            rows = self.pupil_rows(range(lo, hi))
            filled = np.flatnonzero((rows[:, 1] > rows[:, 0]) & (rows[:, 3] > rows[:, 2]))
            if len(filled):
                return min((lo + filled[-1] + 1) / PUPIL_BINS * self.r_max_mm, self.r_max_mm)
            hi = lo
        return 0.0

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
