"""The ghost pass: point and spot lights through a real lens's ghost paths, traced from the light and splatted on the sensor.

Mitsuba traces from the sensor, and a camera ray never hits a light at a point:
neither the light's own image nor its ghosts can come out of the path
tracer. So ghosts are a pass of their own (``[camera.lens] ghosts = true``),
a light tracer in Dr.Jit beside the megakernel, which it leaves untouched:
for each light at a point (:func:`point_lights`) and each path (the direct path, then every
surface pair of :func:`render.camera.lens.ghosts.ghost_pairs` that carries
at least :data:`~render.camera.lens.ghosts.MIN_PAIR_REFLECTANCE`), rays from
the light through a jittered grid over the path's beam on the first vertex
plane (:func:`~render.camera.lens.ghosts.beam_box`) are traced along the
path with the real surfaces and the Fresnel factor of each (what
:func:`~render.camera.lens.ghosts.trace_path` does in numpy, with the same
surface functions), tested for occlusion from
the light to the lens (``scene.ray_test``) and added to the pixel they land
in. A ray's power is the light's intensity times the solid angle it stands
for; a pixel's value is the irradiance that power makes over its area, in
the units of the rendered image (times :attr:`LensSystem.radiance_scale
<render.camera.lens.system.LensSystem.radiance_scale>`), so the pass adds
to the path-traced radiance before the sensor stage.

RGB variants only: the geometry at the d line (as the camera kernel's), the
films' phase at the three channels' wavelengths (a coated lens's ghosts take
a colour). One kernel traces every path of a light: ray ``r`` follows path
``r // rays``, whose surfaces, indices and films it gathers step by step
from tables (:class:`PathTables`); the numbers are data, so a new light
position, pose, f-number, focus or choice of pairs never recompiles (one
kernel per lens structure and number of channels).
"""

from __future__ import annotations

import math

import drjit as dr
import mitsuba as mi
import numpy as np

from ..camera.lens import ghosts as G
from ..camera.lens.fresnel import reflectance
from ..camera.lens.system import D_LINE_NM
from ..camera.lens.trace import TraceSurface, _dot, intersect, refract
from ..camera.model import DEFAULT_GHOST_RAYS
from ..sensor.channels import RGB_WAVELENGTHS_NM


def point_lights(scene, centre_world) -> list[tuple[np.ndarray, np.ndarray]]:
    """``(position (3,) m world, intensity (3,) W/sr towards the lens)`` of every emitter at a point (point and spot lights).

    Asked of the loaded Mitsuba scene itself (``Emitter.sample_direction``
    from the entrance pupil, ``centre_world``): the intensity is what the
    path tracer would use, a spot light's fall-off towards the lens
    included, and follows what a frame set through ``mi.traverse``
    (:meth:`~render.engine.core.Engine.set_emission`); an XML scene's lights
    count too.
    """
    it = dr.zeros(mi.Interaction3f)
    it.p = mi.Point3f(*(float(v) for v in centre_world))
    out = []
    for emitter in scene.emitters():
        if not mi.has_flag(emitter.flags(), mi.EmitterFlags.DeltaPosition):
            continue
        ds, spectrum = emitter.sample_direction(it, mi.Point2f(0.5, 0.5), True)
        position = np.array([ds.p.x[0], ds.p.y[0], ds.p.z[0]], float)
        rgb = np.array([spectrum[c][0] for c in range(3)], float) * float(ds.dist[0]) ** 2
        if rgb.max() > 0.0:
            out.append((position, rgb))
    return out


class PathTables:
    """The surfaces every path meets, step by step, as flat Dr.Jit arrays (row ``path * steps + step``).

    Attributes
    ----------
    paths, steps : int
        How many paths, and the number of surfaces of the lens's longest
        possible path (shorter ones are padded with steps that are not ``live``).
    box : tuple of 4 mi.Float
        Per path, its beam's box on the first vertex plane.
    z, c, conic, semi : mi.Float
        The surface of each step (vertex, curvature, conic, clear aperture).
    aspheric : tuple of mi.Float
        Its polynomial terms, padded with zeros to the lens's most.
    n1, n2 : mi.Float
        Indices before and after it in the order the light meets them (d line).
    reflects, refracts, fresnel, live : mi.Float
        1 or 0: the ray reflects there; it refracts there; the surface has
        Fresnel films (else it transmits 1); the step belongs to the path.
    layers : tuple of (mi.Float, mi.Float)
        Index and thickness (nm) of each film in the order the light meets
        them, padded with index-1, zero-thickness films (which change nothing).
    """

    def __init__(self, **fields):
        self.__dict__.update(fields)

    @classmethod
    def of(cls, system, films, paths, boxes, indices) -> "PathTables":
        steps_of = [G.path_steps(len(system.surfaces), path) for path in paths]
        # the longest path a lens of N surfaces has (pair (0, N - 1): 3 N - 2 surfaces), whichever paths are traced:
        # the kernel's structure then depends on the lens alone, and any choice of pairs reuses it
        steps = max(3 * len(system.surfaces) - 2, max(len(s) for s in steps_of))
        n_asph = max((len(s.aspheric) for s in system.surfaces), default=0)
        n_layers = max((len(f) for f in films if f), default=0)
        rows = len(paths) * steps
        cols = {name: np.zeros(rows) for name in ("z", "c", "conic", "semi", "n1", "n2", "reflects", "refracts", "fresnel", "live")}
        asph = np.zeros((n_asph, rows))
        layer_n, layer_d = np.ones((n_layers, rows)), np.zeros((n_layers, rows))
        for p, path_steps in enumerate(steps_of):
            for k, step in enumerate(path_steps):
                row = p * steps + k
                s = system.surfaces[step.surface]
                n1, n2, layers = G.sides(step, indices, films)
                values = {"z": s.z_mm, "c": s.curvature_per_mm, "conic": s.conic, "semi": s.semi_diameter_mm, "n1": n1, "n2": n2,
                          "reflects": float(step.reflect), "refracts": float(system.refracting[step.surface] and not step.reflect),
                          "fresnel": float(layers is not None), "live": 1.0}
                for name, value in values.items():
                    cols[name][row] = value
                asph[:len(s.aspheric), row] = s.aspheric
                for j, (n_j, d_j) in enumerate(layers or ()):
                    layer_n[j, row], layer_d[j, row] = n_j, d_j
        box = np.asarray(boxes, float)

        def arr(a):
            return mi.Float(np.ascontiguousarray(a, np.float64))

        return cls(paths=len(paths), steps=steps, box=tuple(arr(box[:, i]) for i in range(4)),
                   aspheric=tuple(arr(a) for a in asph), layers=tuple((arr(a), arr(b)) for a, b in zip(layer_n, layer_d)),
                   **{name: arr(a) for name, a in cols.items()})


class GhostPass:
    """The ghost pass of a loaded scene (:mod:`render.engine.ghosts`).

    Parameters
    ----------
    scene : mi.Scene
        For the occlusion test between each light and the lens.
    """

    def __init__(self, scene):
        self.scene = scene

    def image(self, camera, lights, rng: np.random.Generator, rays: int = DEFAULT_GHOST_RAYS, pairs=None, direct: bool = True) -> np.ndarray:
        """The pass's image, (H, W, 3) float32 in the rendered image's units.

        Parameters
        ----------
        camera : CameraModel
            ``model = "lens"``; its pose at the frame's start.
        lights : list of (position, intensity)
            :func:`point_lights` (world metres, W/sr in RGB).
        rng : numpy.random.Generator
            Seeds the rays' jitter (reproducible per frame).
        rays : int
            Per light and path (rounded down to a square grid).
        pairs : sequence of (int, int), optional
            The ghost pairs (default :func:`render.camera.lens.ghosts.active_pairs`).
        direct : bool
            Also the direct path: the light's own image through the lens.
        """
        from .camera import _opaque  # the camera plugin's module needs Mitsuba's variant set: imported when the pass runs

        system, films = camera.lens_system, camera.lens_films
        W, H = camera.width, camera.height
        out = np.zeros((H, W, 3))
        paths = ([None] if direct else []) + list(G.active_pairs(system, films) if pairs is None else pairs)
        if not lights or not paths:
            return out.astype(np.float32)
        coated = any(f for f in films)
        wavelengths = tuple(RGB_WAVELENGTHS_NM) if coated else (RGB_WAVELENGTHS_NM[1],)
        side = max(int(math.isqrt(int(rays))), 1)
        indices_d = system.indices(D_LINE_NM)
        pitch = system.pixel_pitch_mm
        # a ray's power (W) over its pixel's area (m^2), in the image's units
        to_value = system.radiance_scale / (pitch * 1e-3) ** 2
        R = [[_opaque(v) for v in row] for row in np.asarray(camera.R, float)]
        t = [_opaque(v) for v in np.asarray(camera.t, float).ravel()]
        for position, intensity in lights:
            light = G.lens_point(camera, position)
            if light[2] >= 0.0:  # behind the first vertex: no light enters the front of the lens
                continue
            kept = [(path, box) for path in paths if (box := G.beam_box(system, films, light, path, indices_d)) is not None]
            if not kept:
                continue
            tables = PathTables.of(system, films, [path for path, _ in kept], [box for _, box in kept], indices_d)
            seed = int(rng.integers(0, 2 ** 63))
            channels = self._trace(light, tables, side, seed, system, wavelengths, R, t, W, H)
            for c in range(3):
                out[..., c] += channels[c if len(channels) == 3 else 0].reshape(H, W) * to_value * float(intensity[c])
        return out.astype(np.float32)

    def _trace(self, light, tables, side, seed, system, wavelengths, R, t, W, H):
        """Every path's rays in one kernel: the Fresnel-weighted solid angle landing in each pixel, per wavelength (numpy planes).

        Ray ``r`` follows path ``r // side^2``; at step ``k`` it meets the
        surface of the path's table row ``k`` (gathered: the numbers are
        data, so the one kernel serves every pair, pose and setting); steps
        beyond its path's length leave it as it is.
        """
        from .camera import DRJIT, _opaque

        n = side * side
        count = n * tables.paths
        rng = mi.PCG32(count, initstate=dr.opaque(mi.UInt64, seed))
        r = dr.arange(mi.UInt32, count)
        path, k = r // n, r % n

        def at(table, row=None):
            return dr.gather(mi.Float, table, path if row is None else path * tables.steps + row)

        x0, x1, y0, y1 = (at(b) for b in tables.box)
        gx = (mi.Float(k % side) + rng.next_float32()) / side
        gy = (mi.Float(k // side) + rng.next_float32()) / side
        qx, qy = x0 + (x1 - x0) * gx, y0 + (y1 - y0) * gy
        lx, ly, lz = (_opaque(v) for v in light)
        p, d, per_area = G.source_rays((lx, ly, lz), qx, qy, _opaque(G.start_plane_mm(system)), DRJIT)
        ok = mi.Bool(True)
        weights = [mi.Float(1.0) for _ in wavelengths]
        for step in range(tables.steps):
            surf = TraceSurface(at(tables.z, step), at(tables.c, step), at(tables.conic, step),
                                tuple(at(a, step) for a in tables.aspheric), at(tables.semi, step))
            live = at(tables.live, step) > 0.5
            reflects = at(tables.reflects, step) > 0.5
            refracts = at(tables.refracts, step) > 0.5
            fresnel = at(tables.fresnel, step) > 0.5
            n1, n2 = at(tables.n1, step), at(tables.n2, step)
            layers = tuple((at(ln, step), at(ld, step)) for ln, ld in tables.layers)
            hit_p, normal, hit = intersect(surf, p, d, DRJIT)
            cos_i = _dot(normal, d)
            cos_i = dr.select(cos_i < 0.0, -cos_i, cos_i)
            bent, through = refract(d, normal, n1, n2, DRJIT)
            c = _dot(d, normal)
            mirrored = tuple(d[a] - 2.0 * c * normal[a] for a in range(3))
            new_d = tuple(dr.select(reflects, m, dr.select(refracts, b, d_)) for m, b, d_ in zip(mirrored, bent, d))
            for w_index, wl in enumerate(wavelengths):
                r_ = reflectance(cos_i, n1, n2, layers, wl, DRJIT)[2]
                factor = dr.select(reflects, r_, dr.select(refracts & fresnel, 1.0 - r_, 1.0))
                weights[w_index] = dr.select(live, weights[w_index] * factor, weights[w_index])
            ok = ok & (~live | (hit & (~refracts | through)))
            p = tuple(dr.select(live, a, b) for a, b in zip(hit_p, p))
            d = tuple(dr.select(live, a, b) for a, b in zip(new_d, d))
        x, y, ahead = G.to_plane(p, d, _opaque(system.sensor_z_mm))
        u = _opaque(system.cx) - x / _opaque(system.pixel_pitch_mm)
        v = _opaque(system.cy) + y / _opaque(system.pixel_pitch_mm)
        iu, iv = dr.floor(u + 0.5), dr.floor(v + 0.5)
        inside = ok & ahead & (iu >= 0.0) & (iu < W) & (iv >= 0.0) & (iv < H) & dr.isfinite(u) & dr.isfinite(v)
        # occlusion between the light and the ray's point on the first vertex plane (world, metres)
        origin_w = self._to_world((lx, ly, lz), R, t, system)
        target_w = self._to_world((qx, qy, 0.0 * qx), R, t, system)
        ray = mi.Ray3f(origin_w, target_w - origin_w)
        ray.maxt = 1.0 - 1e-4
        visible = ~self.scene.ray_test(ray, inside)
        index = mi.UInt32(dr.select(inside, iv, 0.0)) * W + mi.UInt32(dr.select(inside, iu, 0.0))
        # each ray stands for its box's area over the rays of its path
        share = per_area * (x1 - x0) * (y1 - y0) / n
        keep = inside & visible
        values = [dr.select(keep, share * w, 0.0) for w in weights]
        dr.eval(index, *values)
        # summed on the host in a fixed order (float64): atomic adds from the kernel's threads would land in any order,
        # and the same config must give the same image bit for bit
        pixels = np.asarray(index, np.int64)
        return [np.bincount(pixels, weights=np.asarray(v, np.float64), minlength=W * H) for v in values]

    @staticmethod
    def _to_world(lens_point, R, t, system):
        """World point (m) of a lens-coordinate point (mm), as Dr.Jit arrays: ``R^T (X_c - t)``."""
        from .camera import _opaque

        x, y, z = lens_point
        zc = _opaque(system.entrance_pupil_z_mm)
        c = ((x * 1e-3) - t[0], (-y * 1e-3) - t[1], ((zc - z) * 1e-3) - t[2])
        return mi.Point3f(*(R[0][a] * c[0] + R[1][a] * c[1] + R[2][a] * c[2] for a in range(3)))
