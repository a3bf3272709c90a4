"""The camera as a Mitsuba sensor written in Python: full OpenCV model.

One ray generator serves every model, written with the camera geometry of
:mod:`render.camera` (the very functions the numpy code uses, traced here on
Dr.Jit arrays): pixel -> K^-1 (skew honoured) -> Brown-Conrady undistortion
(Newton) -> chief ray of the model (:func:`render.camera.projection.pixel_ray`)
or thin-lens ray through a point of the aperture towards the plane in focus
(:func:`render.camera.thin_lens.lens_ray`) -> camera pose at the ray's time
(constant linear and angular velocity, rolling shutter row delay) -> world.
A fisheye inverts Kannala-Brandt instead (Newton on ``theta_d(theta)``,
:func:`render.camera.distortion.fisheye_undistort`) and masks the pixels
outside its image circle: their rays carry zero weight and zero length, like
rays outside a time slice. An equirectangular camera maps K^-1's longitude
and latitude to a direction.

Mitsuba traces ``sample_ray`` into its megakernel. Every number that a frame
may change is a ``dr.opaque`` value, so changing the pose, intrinsics,
distortion, lens, exposure or line time never recompiles. What changes the
structure of the program (orthographic or not, distortion on or off, thin
lens or not, fisheye or equirectangular, motion or rolling shutter on or off)
is fixed when the scene is loaded; the fisheye's image circle is data.

Film coordinates: the film is one tile of the image (:mod:`render.engine.tiles`)
whose top-left pixel is the opaque ``(tile_x, tile_y)``. Mitsuba's
``sample2`` covers the film with pixel ``i`` spanning ``[i, i+1)``; OpenCV
puts the centre of pixel 0 at 0, so ``u = tile_x + sample2.x * tile_width - 0.5``.
"""

from __future__ import annotations

import drjit as dr
import mitsuba as mi
import numpy as np
from numpy.typing import ArrayLike

from ..camera.arith import Arith
from ..camera.distortion import fisheye_undistort, undistort
from ..camera.extrinsics import camera_centre
from ..camera.intrinsics import pixel_to_normalised
from ..camera.lens.fresnel import path_transmittance
from ..camera.lens.system import ray_test
from ..camera.lens.trace import TraceSurface, trace
from ..camera.model import CameraModel
from ..camera.projection import in_image_circle, normalised_ray
from ..camera.thin_lens import lens_ray
from ..sensor.channels import RGB_WAVELENGTHS_NM
from . import pupil_search
from .slices import row_overlap

PLUGIN = "opencv_camera"
#: Dr.Jit's elementary functions for the shared camera geometry (render.camera.arith)
DRJIT = Arith(sqrt=dr.sqrt, sin=dr.sin, cos=dr.cos, atan2=dr.atan2, minimum=dr.minimum, maximum=dr.maximum, select=dr.select)


def _opaque(value):
    return dr.opaque(mi.Float, float(value))


class OpenCVCamera(mi.Sensor):
    """Mitsuba sensor plugin ``opencv_camera``.

    Structural properties (fixed for the life of the scene): ``model`` (the
    camera model's name; ``fisheye`` and ``equirectangular`` have their own
    branches), the booleans ``orthographic``, ``thin_lens``, ``distorted``,
    ``timed`` (camera motion,
    rolling shutter or moving objects: each ray gets a time within the frame,
    restricted to the current time slice, :meth:`set_slice`), and the image
    size ``image_width``, ``image_height`` (the film is one tile of it).
    Everything else is set with :meth:`configure` and :meth:`set_tile`.
    """

    def __init__(self, props):
        super().__init__(props)
        self.orthographic = bool(props.get("orthographic", False))
        self.thin_lens = bool(props.get("thin_lens", False))
        self.distorted = bool(props.get("distorted", False))
        self.timed = bool(props.get("timed", False))
        self.model = str(props.get("model", "orthographic" if self.orthographic else "thin_lens" if self.thin_lens else "pinhole"))
        self.fisheye = self.model == "fisheye"
        self.equirectangular = self.model == "equirectangular"
        self.real_lens = self.model == "lens"
        # a real lens's structure: per surface "<aspheric terms>:<refracts 0/1>:<thin films, -1 no reflection>", comma separated
        structure = str(props.get("lens_structure", "")) if self.real_lens else ""
        self.lens_structure = [tuple(int(x) for x in item.split(":")) for item in structure.split(",") if item]
        self.dispersion = self.real_lens and mi.is_spectral
        size = self.film().size()
        self.tile_width, self.tile_height = int(size[0]), int(size[1])
        self.width = int(props.get("image_width", self.tile_width))
        self.height = int(props.get("image_height", self.tile_height))
        self.set_tile(0, 0)
        self._set(fx=1.0, fy=1.0, cx=0.0, cy=0.0, skew=0.0, dist=np.zeros(8), Rc2w=np.eye(3),
                  centre=np.zeros(3), lens_radius=0.0, focus=1.0, exposure=0.0, line_time=0.0,
                  velocity=np.zeros(3), axis=np.array([0.0, 0.0, 1.0]), omega=0.0, circle=np.pi)
        self.set_slice(*row_overlap(self.height, 0.0, 0.0, -np.inf, np.inf))

    # ------------------------------------------------------------ parameters
    def _set(self, fx, fy, cx, cy, skew, dist, Rc2w, centre, lens_radius, focus, exposure, line_time,
             velocity, axis, omega, circle):
        fx, fy, cx, cy, skew = (_opaque(v) for v in (fx, fy, cx, cy, skew))
        self.K = [[fx, skew, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]]
        self.k = [_opaque(v) for v in dist]
        self.Rc2w = [[_opaque(Rc2w[i, j]) for j in range(3)] for i in range(3)]
        self.centre = mi.Point3f(*(_opaque(v) for v in centre))
        self.lens_radius, self.focus = _opaque(lens_radius), _opaque(focus)
        self.exposure, self.line_time = _opaque(exposure), _opaque(line_time)
        self.velocity = mi.Vector3f(*(_opaque(v) for v in velocity))
        self.axis = mi.Vector3f(*(_opaque(v) for v in axis))
        self.omega = _opaque(omega)
        self.circle = _opaque(circle)  # fisheye: theta_d at the edge of the image circle

    def configure(self, cam: CameraModel, exposure_s: float = 0.0, line_time_s: float = 0.0) -> None:
        """Set every tunable from a :class:`render.camera.model.CameraModel`.

        Parameters
        ----------
        cam : CameraModel
        exposure_s : float
            Exposure of one row (seconds); rays are spread over it when the
            camera is ``timed``.
        line_time_s : float
            Rolling-shutter delay between consecutive rows (seconds).
        """
        K = cam.K
        w = np.asarray(cam.angular_velocity_radps, float)
        omega = float(np.linalg.norm(w))
        self._set(
            fx=K[0, 0], fy=K[1, 1], cx=K[0, 2], cy=K[1, 2], skew=K[0, 1], dist=cam.dist,
            Rc2w=np.asarray(cam.R, float).T, centre=camera_centre(cam.R, cam.t),
            lens_radius=cam.aperture_diameter_m / 2.0, focus=cam.focus_distance_m or 1.0,
            exposure=exposure_s, line_time=line_time_s, velocity=cam.linear_velocity_mps,
            axis=w / omega if omega > 0 else np.array([0.0, 0.0, 1.0]), omega=omega,
            circle=cam.image_circle_radius if self.fisheye else np.pi,
        )
        self.set_slice(*row_overlap(self.height, line_time_s, exposure_s, -np.inf, np.inf))
        if self.real_lens:
            self._set_lens(cam.lens_system, cam.lens_films)

    def _set_lens(self, system, films=None) -> None:
        """The opaque numbers of a real lens (:class:`render.camera.lens.system.LensSystem`) and its surfaces' films.

        ``films``: per surface ``None`` (transmits 1) or its thin films
        (:func:`render.camera.lens.coatings.surface_films`); ``None``: no surface reflects.
        """
        films = tuple(films) if films is not None else (None,) * len(system.surfaces)
        if len(system.surfaces) != len(self.lens_structure) or any(
                (len(s.aspheric), int(r), -1 if f is None else len(f)) != k
                for s, r, f, k in zip(system.surfaces, system.refracting, films, self.lens_structure)):
            raise ValueError("the lens's structure (surfaces, aspheric terms, coatings) is compiled into the kernel: load a new Engine")
        # the films' numbers are data: another thickness or index never recompiles
        self.lens_films = [None if f is None else tuple((_opaque(n), _opaque(d)) for n, d in f) for f in films]
        self.coated = any(f for f in films)

        def surfaces(apertures):
            return [TraceSurface(_opaque(s.z_mm), _opaque(s.curvature_per_mm), _opaque(s.conic), tuple(_opaque(a) for a in s.aspheric),
                                 _opaque(s.semi_diameter_mm) if apertures else float("inf")) for s in system.surfaces]

        self.lens_surfaces, self.chief_surfaces = surfaces(True), surfaces(False)
        self.lens_refracting = [bool(k[1]) for k in self.lens_structure]
        self.d_indices = [_opaque(n) for n in system.indices()]
        self.d_indices[0] = 1.0  # object space is air
        if self.dispersion:
            table = system.index_table()
            self.index_tables = [None if np.all(row == 1.0) else mi.Float(np.asarray(row, np.float64)) for row in table.indices]
            self.table_start_nm, self.table_step_nm, self.table_size = table.start_nm, table.step_nm, table.indices.shape[1]
        self.sensor_z, self.rear_z = _opaque(system.sensor_z_mm), _opaque(system.rear_z_mm)
        self.pitch_mm, self.axis_u, self.axis_v = _opaque(system.pixel_pitch_mm), _opaque(system.cx), _opaque(system.cy)
        self.pupil_z = _opaque(system.entrance_pupil_z_mm)
        self.r_max = _opaque(system.r_max_mm)
        self.lens_norm = _opaque(system.radiance_scale)
        with ray_test(pupil_search.passes, pupil_search.BAND):  # a new f-number or focus: its boxes searched by Dr.Jit, the same as numpy's
            self.lens_circle = _opaque(system.image_circle_mm)
            self.pupil_bounds = mi.Float(np.asarray(system.pupil_bounds, np.float64).ravel())
        self.pupil_bins = len(system.pupil_bounds)
        self.chief_aim = mi.Float(np.asarray(system.chief_aim, np.float64))
        self.chief_samples = len(system.chief_aim)

    def set_tile(self, x0: int, y0: int) -> None:
        """Render the tile whose top-left pixel is ``(x0, y0)`` of the image (data: no recompile)."""
        self.tile_x, self.tile_y = _opaque(x0), _opaque(y0)

    def set_slice(self, start_s: ArrayLike, length_s: ArrayLike, weight: ArrayLike) -> None:
        """Restrict each row's ray times to its share of the current time slice.

        Moving objects are rendered in slices (:mod:`render.engine.slices`,
        :func:`~render.engine.slices.row_overlap` gives these arrays;
        the whole frame is the slice ``(-inf, inf)``). The arrays are computed
        in float64 on the host, so that the slices of a row sum to 1 to float32
        precision whatever the absolute time; they are data, not literals, so
        changing them never recompiles.

        Parameters
        ----------
        start_s, length_s, weight : (H,) array_like
            Per row: start and length (seconds) of the time interval its rays
            sample uniformly, and the weight of those rays.
        """
        self.slice_start = mi.Float(np.asarray(start_s, np.float64))
        self.slice_length = mi.Float(np.asarray(length_s, np.float64))
        self.slice_weight = mi.Float(np.asarray(weight, np.float64))

    # ------------------------------------------------------------ geometry
    def _to_world(self, v, tau):
        """Rotate a camera-frame vector to world at time ``tau`` (seconds)."""
        R = self.Rc2w
        w = mi.Vector3f(
            R[0][0] * v.x + R[0][1] * v.y + R[0][2] * v.z,
            R[1][0] * v.x + R[1][1] * v.y + R[1][2] * v.z,
            R[2][0] * v.x + R[2][1] * v.y + R[2][2] * v.z,
        )
        if self.timed:  # Rodrigues: rotation by omega * tau about the world axis
            theta = self.omega * tau
            s, c = dr.sincos(theta)
            k = self.axis
            w = w * c + dr.cross(k, w) * s + k * (dr.dot(k, w) * (1.0 - c))
        return w

    def centre_at(self, tau: mi.Float | float) -> mi.Point3f:
        """World position of the camera centre at time ``tau`` (seconds)."""
        if self.timed:
            return self.centre + self.velocity * tau
        return self.centre

    def rays(self, u: mi.Float, v: mi.Float, aperture: mi.Point2f | None, tau: mi.Float | float) -> tuple[mi.Point3f, mi.Vector3f]:
        """World-space rays through OpenCV pixel coordinates (:meth:`masked_rays` without the mask)."""
        origin, direction, _ = self.masked_rays(u, v, aperture, tau)
        return origin, direction

    def masked_rays(self, u: mi.Float, v: mi.Float, aperture: mi.Point2f | None,
                    tau: mi.Float | float) -> tuple[mi.Point3f, mi.Vector3f, mi.Bool | bool]:
        """World-space rays through OpenCV pixel coordinates, and which of them the camera really has.

        Parameters
        ----------
        u, v : mi.Float
            Pixel coordinates (pixel centres are integers).
        aperture : mi.Point2f or None
            Point on the unit square mapped to the aperture disk; ``None`` is
            the lens centre (the chief ray).
        tau : mi.Float or float
            Time since the start of the frame (seconds).

        Returns
        -------
        origin : mi.Point3f
        direction : mi.Vector3f
            Unit length.
        inside : mi.Bool or bool
            Fisheye: inside the image circle (outside it the direction is
            the optical axis, a placeholder); ``True`` for the other models.
        """
        xd, yd = pixel_to_normalised(u, v, self.K)
        inside = True
        if self.fisheye:
            x, y = fisheye_undistort(xd, yd, self.k, DRJIT) if self.distorted else (xd, yd)
            o, d = normalised_ray(x, y, "fisheye", DRJIT)
            inside = in_image_circle(xd, yd, self.circle)
            d = tuple(dr.select(inside, c, axis) for c, axis in zip(d, (0.0, 0.0, 1.0)))
        elif self.equirectangular:
            o, d = normalised_ray(xd, yd, "equirectangular", DRJIT)
        elif self.real_lens:  # the chief ray at the design wavelength (ground truth, probes)
            o, d, inside, _ = self._lens_ray(u, v, None, None)
        else:
            o, d = self._perspective_ray(xd, yd, aperture)
        o_c, d_c = mi.Vector3f(*o), mi.Vector3f(*d)
        origin = self.centre_at(tau) + self._to_world(o_c, tau)
        direction = dr.normalize(self._to_world(d_c, tau))
        return mi.Point3f(origin), direction, inside

    def _lens_ray(self, u, v, aperture, wavelength):
        """Camera-frame ray (metres) of a real lens through pixel ``(u, v)``.

        ``aperture`` ``None``: the chief ray (aimed through the stop centre
        from the table, every clear aperture ignored) at the d line, which
        the camera has only inside the image circle. Else a
        point of the unit square mapped onto the pixel's exit-pupil box; the
        indices are those of ``wavelength`` (nm) with dispersion, else the d
        line's. Returns origin, direction, the ray passes, and its weight
        ``cos^4(theta) A / d^2`` (:mod:`render.camera.lens.system`) times the
        Fresnel transmission of its surfaces (:meth:`_transmittance`).
        """
        xs = -(u - self.axis_u) * self.pitch_mm
        ys = (v - self.axis_v) * self.pitch_mm
        r = dr.sqrt(xs * xs + ys * ys)
        c = dr.select(r > 0.0, xs / dr.maximum(r, 1e-30), 1.0)
        s = dr.select(r > 0.0, ys / dr.maximum(r, 1e-30), 0.0)
        if aperture is None:
            x = dr.minimum(r / self.r_max, 1.0) * (self.chief_samples - 1)
            i = mi.UInt32(dr.minimum(dr.floor(x), self.chief_samples - 2))
            f = x - mi.Float(i)
            aim = dr.gather(mi.Float, self.chief_aim, i) * (1.0 - f) + dr.gather(mi.Float, self.chief_aim, i + 1) * f
            px, py, area = aim, 0.0, 1.0
            surfaces, indices = self.chief_surfaces, self.d_indices
        else:
            j = mi.UInt32(dr.minimum(dr.floor(r / self.r_max * self.pupil_bins), self.pupil_bins - 1)) * 4
            x0, x1 = dr.gather(mi.Float, self.pupil_bounds, j), dr.gather(mi.Float, self.pupil_bounds, j + 1)
            y0, y1 = dr.gather(mi.Float, self.pupil_bounds, j + 2), dr.gather(mi.Float, self.pupil_bounds, j + 3)
            px, py, area = x0 + (x1 - x0) * aperture.x, y0 + (y1 - y0) * aperture.y, (x1 - x0) * (y1 - y0)
            surfaces = self.lens_surfaces
            indices = self._indices(wavelength) if self.dispersion and wavelength is not None else self.d_indices
        xr, yr = c * px - s * py, s * px + c * py
        d = dr.normalize(mi.Vector3f(xr - xs, yr - ys, self.rear_z - self.sensor_z))
        incidence = [] if aperture is not None else None
        p, d_out, ok = trace((xs, ys, mi.Float(self.sensor_z)), (d.x, d.y, d.z), surfaces, indices, self.lens_refracting, True, DRJIT,
                             incidence=incidence)
        ok = ok & (d_out[2] < 0.0)
        if aperture is None:  # no light reaches beyond the image circle: no labels there either
            ok = ok & (r <= self.lens_circle)
        cos2 = d.z * d.z
        weight = cos2 * cos2 * area * self.lens_norm / ((self.sensor_z - self.rear_z) * (self.sensor_z - self.rear_z))
        if incidence:
            weight = weight * self._transmittance(incidence, indices, wavelength)
        origin = (p[0] * 1e-3, -p[1] * 1e-3, (self.pupil_z - p[2]) * 1e-3)
        direction = tuple(dr.select(ok, c_, a) for c_, a in zip((d_out[0], -d_out[1], -d_out[2]), (0.0, 0.0, 1.0)))
        return origin, direction, ok, weight

    def _transmittance(self, incidence, indices, wavelength):
        """Fresnel transmission of a traced ray's surfaces (:func:`render.camera.lens.fresnel.path_transmittance`).

        With dispersion, at the ray's (hero) wavelength. In the RGB variant
        the ray's indices are the d line's; bare glass then transmits the same
        in every channel (a float), coated glass a colour: its films' phase
        at each channel's wavelength (``RGB_WAVELENGTHS_NM``).
        """
        if self.dispersion and wavelength is not None:
            return path_transmittance(incidence, indices, self.lens_films, True, wavelength, DRJIT)
        if not self.coated:
            return path_transmittance(incidence, indices, self.lens_films, True, RGB_WAVELENGTHS_NM[1], DRJIT)
        return mi.Color3f(*(path_transmittance(incidence, indices, self.lens_films, True, w, DRJIT) for w in RGB_WAVELENGTHS_NM))

    def _indices(self, wavelength):
        """Each medium's index at ``wavelength`` (nm), interpolated in its catalogue table."""
        x = dr.clip((wavelength - self.table_start_nm) / self.table_step_nm, 0.0, self.table_size - 1.0)
        i = mi.UInt32(dr.minimum(dr.floor(x), self.table_size - 2))
        f = x - mi.Float(i)
        out = [1.0]
        for table in self.index_tables[1:]:
            out.append(1.0 if table is None else dr.gather(mi.Float, table, i) * (1.0 - f) + dr.gather(mi.Float, table, i + 1) * f)
        return out

    def _perspective_ray(self, xd, yd, aperture):
        """Camera-frame ray of the pinhole, thin-lens and orthographic models."""
        x, y = undistort(xd, yd, self.k) if self.distorted and not self.orthographic else (xd, yd)
        if self.thin_lens and aperture is not None:
            a = mi.warp.square_to_uniform_disk_concentric(aperture) * self.lens_radius
            o, d = lens_ray(x, y, a.x, a.y, self.focus)
        else:
            o, d = normalised_ray(x, y, "orthographic" if self.orthographic else "pinhole")
        return o, d

    def _traced_lens_ray(self, u, v, aperture, tau, wavelengths):
        """World ray of a real lens through a point of the exit pupil, whether it passes, and its weight (a spectrum).

        With dispersion the ray is bent with the first (hero) wavelength's
        indices, so it carries only that wavelength: the others get weight 0
        and the hero 4 (the film averages the 4 wavelengths), which keeps the
        estimate unbiased.
        """
        o, d, ok, w = self._lens_ray(u, v, aperture, wavelengths[0] if self.dispersion else None)
        weight = mi.Spectrum(w)
        if self.dispersion:
            hero = dr.zeros(mi.Spectrum)
            hero[0] = 4.0
            weight = weight * hero
        origin = self.centre_at(tau) + self._to_world(mi.Vector3f(*o), tau)
        direction = dr.normalize(self._to_world(mi.Vector3f(*d), tau))
        return mi.Point3f(origin), direction, ok, weight

    def forward_axis(self, tau: mi.Float | float) -> mi.Vector3f:
        """World direction of the optical axis (+z) at time ``tau``."""
        return self._to_world(mi.Vector3f(0.0, 0.0, 1.0), tau)

    def row_time(self, row: mi.Float, fraction: mi.Float | float) -> mi.Float:
        """Time of a ray in ``row`` at ``fraction`` (0..1) of that row's exposure."""
        return row * self.line_time + fraction * self.exposure

    def slice_time(self, row: mi.Float, fraction: mi.Float) -> tuple[mi.Float, mi.Float]:
        """Time and weight of a ray in ``row`` within the current time slice (:meth:`set_slice`).

        The ray's time is uniform (``fraction`` in 0..1) over the overlap of
        the row's window ``[row * line_time, row * line_time + exposure]``
        with the slice; its weight is ``overlap / exposure``, so the slices of
        a frame sum to the average over the row's exposure. With
        ``exposure = 0`` the row is the instant ``row * line_time`` and the
        weight is 1 inside the slice, 0 outside.

        Returns
        -------
        tau : mi.Float
            Seconds since the start of the frame.
        weight : mi.Float
            In [0, 1].
        """
        r = mi.UInt32(dr.minimum(row, self.height - 1))  # rows of a padded edge tile take the last row's times
        tau = dr.gather(mi.Float, self.slice_start, r) + fraction * dr.gather(mi.Float, self.slice_length, r)
        return tau, dr.gather(mi.Float, self.slice_weight, r)

    # ------------------------------------------------------------ Mitsuba API
    def sample_ray(self, time: mi.Float, sample1: mi.Float, sample2: mi.Point2f, sample3: mi.Point2f,
                   active: mi.Bool | bool = True) -> tuple[mi.Ray3f, mi.Spectrum]:
        u = self.tile_x + sample2.x * self.tile_width - 0.5
        v = self.tile_y + sample2.y * self.tile_height - 0.5
        tau, share = 0.0, None
        if self.timed:  # the shutter is [0, 1]: Mitsuba's time is the exposure fraction
            tau, share = self.slice_time(self.tile_y + dr.floor(sample2.y * self.tile_height), time)
        if mi.is_spectral:
            wavelengths, weight = self.sample_wavelengths(dr.zeros(mi.SurfaceInteraction3f), sample1, active)
        else:
            wavelengths, weight = dr.zeros(mi.Color0f), mi.Spectrum(1.0)
        if self.real_lens:
            origin, direction, inside, lens_weight = self._traced_lens_ray(u, v, sample3, tau, wavelengths)
            weight = weight * lens_weight
        else:
            origin, direction, inside = self.masked_rays(u, v, sample3, tau)
        ray = mi.Ray3f(origin, direction, time, wavelengths)
        if share is not None:
            weight = weight * share
            # a ray outside the current time slice contributes nothing: a zero
            # length makes the path tracer stop at its first intersection
            ray.maxt = dr.select(share > 0.0, ray.maxt, 0.0)
        if inside is not True:  # outside a fisheye's image circle: black, in the same way
            weight = dr.select(inside, weight, 0.0)
            ray.maxt = dr.select(inside, ray.maxt, 0.0)
        return ray, weight

    def sample_ray_differential(self, time: mi.Float, sample1: mi.Float, sample2: mi.Point2f, sample3: mi.Point2f,
                                active: mi.Bool | bool = True) -> tuple[mi.RayDifferential3f, mi.Spectrum]:
        ray, weight = self.sample_ray(time, sample1, sample2, sample3, active)
        return mi.RayDifferential3f(ray), weight

    def bbox(self) -> mi.ScalarBoundingBox3f:
        # the scene's bounds include its sensors: directional and environment
        # lights size their bounding sphere from them
        c = self.centre
        return mi.ScalarBoundingBox3f(mi.ScalarPoint3f(c.x[0], c.y[0], c.z[0]))

    def to_string(self) -> str:
        return (f"OpenCVCamera[{self.width}x{self.height} in tiles of {self.tile_width}x{self.tile_height}, model={self.model}, "
                f"lens surfaces={len(self.lens_structure)}, "
                f"orthographic={self.orthographic}, thin_lens={self.thin_lens}, distorted={self.distorted}, timed={self.timed}]")


def register() -> None:
    """Register the plugin with Mitsuba (once per variant)."""
    mi.register_sensor(PLUGIN, lambda props: OpenCVCamera(props))
