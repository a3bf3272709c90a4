"""The ghost pass: point lights through a real lens's ghost paths, traced from the light and splatted on the sensor.

Mitsuba traces from the sensor, and a camera ray never hits a point light:
neither the light's own image nor its ghosts can come out of the path
tracer. So ghosts are a pass of their own (``[camera.lens] ghosts = true``),
a light tracer in Dr.Jit beside the megakernel, which it leaves untouched:
for each point light of the scene and each path (the direct path, then every
surface pair of :func:`render.camera.lens.ghosts.ghost_pairs` that carries
at least :data:`~render.camera.lens.ghosts.MIN_PAIR_REFLECTANCE`), rays from
the light through a jittered grid over the path's beam on the first vertex
plane (:func:`~render.camera.lens.ghosts.beam_box`) are traced along the
path with the real surfaces and the Fresnel factor of each
(:func:`~render.camera.lens.ghosts.trace_path`), tested for occlusion from
the light to the lens (``scene.ray_test``) and added to the pixel they land
in. A ray's power is the light's intensity times the solid angle it stands
for; a pixel's value is the irradiance that power makes over its area, in
the units of the rendered image (times :attr:`LensSystem.radiance_scale
<render.camera.lens.system.LensSystem.radiance_scale>`), so the pass adds
to the path-traced radiance before the sensor stage.

RGB variants only: the geometry at the d line (as the camera kernel's), the
films' phase at the three channels' wavelengths (a coated lens's ghosts take
a colour). Each path is one small kernel, its numbers ``dr.opaque``: a new
light position, pose, f-number or focus never recompiles.
"""

from __future__ import annotations

import math

import drjit as dr
import mitsuba as mi
import numpy as np

from ..camera.lens import ghosts as G
from ..camera.lens.system import D_LINE_NM
from ..camera.lens.trace import TraceSurface
from ..sensor.channels import RGB_WAVELENGTHS_NM
from .camera import DRJIT, _opaque

#: rays per light and path unless ``camera.lens.ghost_rays`` says
DEFAULT_RAYS = 1 << 18


def point_lights(scene_description, intensity_overrides: dict | None = None) -> list[tuple[np.ndarray, np.ndarray]]:
    """``(position (3,) m world, intensity (3,) W/sr)`` of every point light of a scene description."""
    if scene_description is None:
        return []
    overrides = intensity_overrides or {}
    out = []
    for index, light in enumerate(scene_description.lights):
        if light.type == "point":
            rgb = overrides.get(index, light.intensity)
            out.append((np.asarray(light.position, float), np.broadcast_to(np.asarray(rgb, float), (3,)).copy()))
    return out


class GhostPass:
    """The ghost pass of a loaded scene (:mod:`render.engine.ghosts`).

    Parameters
    ----------
    scene : mi.Scene
        For the occlusion test between each light and the lens.
    """

    def __init__(self, scene):
        self.scene = scene

    def image(self, camera, lights, rng: np.random.Generator, rays: int = DEFAULT_RAYS, pairs=None, direct: bool = True) -> np.ndarray:
        """The pass's image, (H, W, 3) float32 in the rendered image's units.

        Parameters
        ----------
        camera : CameraModel
            ``model = "lens"``; its pose at the frame's start.
        lights : list of (position, intensity)
            :func:`point_lights`.
        rng : numpy.random.Generator
            Seeds the rays' jitter (reproducible per frame).
        rays : int
            Per light and path (rounded down to a square grid).
        pairs : sequence of (int, int), optional
            The ghost pairs (default :func:`render.camera.lens.ghosts.active_pairs`).
        direct : bool
            Also the direct path: the light's own image through the lens.
        """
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
        # the lens as opaque numbers (the structure of a path is its code; the numbers are data)
        surfaces = [TraceSurface(_opaque(s.z_mm), _opaque(s.curvature_per_mm), _opaque(s.conic), tuple(_opaque(a) for a in s.aspheric),
                                 _opaque(s.semi_diameter_mm)) for s in system.surfaces]
        indices = [1.0] + [_opaque(n) for n in indices_d[1:]]
        dfilms = [None if f is None else tuple((_opaque(n), _opaque(d)) for n, d in f) for f in films]
        pitch = system.pixel_pitch_mm
        # a ray's power (W) over its pixel's area (m^2), in the image's units
        to_value = system.radiance_scale / (pitch * 1e-3) ** 2
        R = [[_opaque(v) for v in row] for row in np.asarray(camera.R, float)]
        t = [_opaque(v) for v in np.asarray(camera.t, float).ravel()]
        for position, intensity in lights:
            light = G.lens_point(camera, position)
            if light[2] >= 0.0:  # behind the first vertex: no light enters the front of the lens
                continue
            for path in paths:
                box = G.beam_box(system, films, light, path, indices_d)
                if box is None:
                    continue
                seed = int(rng.integers(0, 2 ** 63))
                channels = self._path(light, box, path, side, seed, surfaces, indices, dfilms, system, wavelengths, R, t, W, H)
                per_ray = (box[1] - box[0]) * (box[3] - box[2]) / (side * side) * to_value
                for c in range(3):
                    plane = channels[c if len(channels) == 3 else 0]
                    out[..., c] += plane.reshape(H, W) * per_ray * float(intensity[c])
        return out.astype(np.float32)

    def _path(self, light, box, path, side, seed, surfaces, indices, films, system, wavelengths, R, t, W, H):
        """One path's rays: the Fresnel-weighted solid angle per unit area landing in each pixel, per wavelength (numpy planes)."""
        n = side * side
        rng = mi.PCG32(n, initstate=dr.opaque(mi.UInt64, seed))
        k = dr.arange(mi.UInt32, n)
        x0, x1, y0, y1 = (_opaque(v) for v in box)
        gx = (mi.Float(k % side) + rng.next_float32()) / side
        gy = (mi.Float(k // side) + rng.next_float32()) / side
        qx, qy = x0 + (x1 - x0) * gx, y0 + (y1 - y0) * gy
        lx, ly, lz = (_opaque(v) for v in light)
        p, d, per_area = G.source_rays((lx, ly, lz), qx, qy, _opaque(G.start_plane_mm(system)), DRJIT)
        steps = G.path_steps(len(surfaces), path)
        p, d, ok, weights = G.trace_path(p, d, steps, surfaces, indices, system.refracting, films, wavelengths, DRJIT)
        sensor_z = _opaque(system.sensor_z_mm)
        x, y, ahead = G.to_plane(p, d, sensor_z)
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
        planes = []
        for w in weights:
            target = dr.zeros(mi.Float, W * H)
            dr.scatter_reduce(dr.ReduceOp.Add, target, per_area * w, index, inside & visible)
            planes.append(target)
        dr.eval(*planes)
        return [np.asarray(plane, np.float64) for plane in planes]

    @staticmethod
    def _to_world(lens_point, R, t, system):
        """World point (m) of a lens-coordinate point (mm), as Dr.Jit arrays: ``R^T (X_c - t)``."""
        x, y, z = lens_point
        zc = _opaque(system.entrance_pupil_z_mm)
        c = ((x * 1e-3) - t[0], (-y * 1e-3) - t[1], ((zc - z) * 1e-3) - t[2])
        return mi.Point3f(*(R[0][a] * c[0] + R[1][a] * c[1] + R[2][a] * c[2] for a in range(3)))
