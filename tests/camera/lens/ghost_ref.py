"""An independent paraxial ghost analysis for the ghost tests: the test's own ABCD matrices and Fresnel closed forms.

Written from the textbook, not from ``render.camera.lens.ghosts``: a ray is
``(y, u)`` (height, slope ``dy/dz``); a transfer over the signed axial
distance ``d`` is ``[[1, d], [0, 1]]``; refraction from index ``n`` into
``n'`` at curvature ``c`` is ``[[1, 0], [-(n' - n) c / n', n / n']]``, and a
reflection is the same with ``n' = -n`` (the unfolded-mirror convention,
Hecht, *Optics*, §6.2; Welford, *Aberrations of Optical Systems*, §2.5):
``[[1, 0], [-2c, -1]]``. Indices come from the prescription's glass (its
catalogue formula at the d line); the reflectance of a bare surface at
normal incidence is Fresnel's ``((n1 - n2) / (n1 + n2))^2`` and its
transmittance ``1 - R``.
"""

from __future__ import annotations

import numpy as np

D_NM = 587.56


def media(prescription):
    """Index before surface 0 (air), then after each surface, at the d line."""
    return [1.0] + [1.0 if s.medium is None else float(s.medium.index(D_NM)) for s in prescription.surfaces]


def unfolded_path(prescription, pair):
    """The surfaces a ray meets along ghost pair ``(i, j)`` (``None``: the direct path), as (surface, reflects, n before, n after), signed n."""
    k_all = len(prescription.surfaces)
    n = media(prescription)
    if pair is None:
        order = [(k, False, +1) for k in range(k_all)]
    else:
        i, j = pair
        order = ([(k, False, +1) for k in range(j)] + [(j, True, +1)] + [(k, False, -1) for k in range(j - 1, i, -1)]
                 + [(i, True, -1)] + [(k, False, +1) for k in range(i + 1, k_all)])
    out = []
    for k, reflects, direction in order:
        before = n[k] if direction > 0 else n[k + 1]
        after = n[k + 1] if direction > 0 else n[k]
        out.append((k, reflects, before, after, direction))
    return out


def crossings(prescription, pair, sensor_z_mm):
    """Per surface met: (surface, matrix from (y, u) on the plane z = 0 to (y, u) there); and the matrix to the sensor."""
    z = prescription.vertices_mm()
    M, here, sign, out = np.eye(2), 0.0, 1.0, []
    for k, reflects, before, after, direction in unfolded_path(prescription, pair):
        M = np.array([[1.0, z[k] - here], [0.0, 1.0]]) @ M
        here = z[k]
        c = prescription.surfaces[k].curvature_per_mm
        n1 = sign * before
        n2 = -n1 if reflects else sign * after
        M = np.array([[1.0, 0.0], [-(n2 - n1) * c / n2, n1 / n2]]) @ M
        if reflects:
            sign = -sign
        out.append((k, M))
    return out, np.array([[1.0, sensor_z_mm - here], [0.0, 1.0]]) @ M


def fresnel_factor(prescription, pair):
    """Normal incidence: the product of the two reflectances and of the transmittances of the other glass surfaces met."""
    w = 1.0
    for k, reflects, before, after, _ in unfolded_path(prescription, pair):
        if before == after:
            continue
        r = ((before - after) / (before + after)) ** 2
        w *= r if reflects else 1.0 - r
    return w


def ghost_footprint(prescription, pair, sensor_z_mm, light_mm, grid=801):
    """The paraxial ghost of a point source: the rays over the first vertex plane that pass every clear aperture, paraxially.

    Returns the centroid (x, y) on the sensor (mm, weighted by the solid
    angle of each ray), the accepted area of the plane z = 0 (mm^2), the
    solid angle the accepted rays fill (sr) and the radius of the ghost's
    footprint on the sensor (mm); ``None`` when no ray passes.
    """
    surfaces = prescription.surfaces
    cross, S = crossings(prescription, pair, sensor_z_mm)
    reach = surfaces[0].semi_diameter_mm * 1.3
    g = np.linspace(-reach, reach, grid)
    X, Y = np.meshgrid(g, g, indexing="ij")
    lx, ly, lz = light_mm
    ux, uy = (X - lx) / -lz, (Y - ly) / -lz
    ok = np.ones_like(X, bool)
    for k, M in cross:
        hx, hy = M[0, 0] * X + M[0, 1] * ux, M[0, 0] * Y + M[0, 1] * uy
        ok &= hx * hx + hy * hy <= surfaces[k].semi_diameter_mm ** 2
    sx, sy = S[0, 0] * X + S[0, 1] * ux, S[0, 0] * Y + S[0, 1] * uy
    r2 = (X - lx) ** 2 + (Y - ly) ** 2 + lz * lz
    omega = -lz / r2 ** 1.5 * (g[1] - g[0]) ** 2  # cos(theta) dA / r^2 per grid cell
    w = np.where(ok, omega, 0.0)
    if not ok.any():
        return None
    cx, cy = (w * sx).sum() / w.sum(), (w * sy).sum() / w.sum()
    radius = np.sqrt(((sx - cx) ** 2 + (sy - cy) ** 2)[ok].max())
    return (cx, cy), ok.sum() * (g[1] - g[0]) ** 2, w.sum(), radius
