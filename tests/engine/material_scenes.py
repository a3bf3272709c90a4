"""What the material tests share: a textured quad seen head-on by an orthographic camera, rendered tiny.

The quad is the square [-1, 1]^2 in the plane z = 0, facing +z, with glTF
texture coordinates (``(0, 0)`` at its top-left corner ``(-1, +1)``, v down)
given to Mitsuba unchanged, as :mod:`render.engine.materials` requires. The
camera looks down -z with +y up, so image row 0 sees the quad's top edge and
pixel (row i, column j) of an N x N film sees the centre of texel (i, j) of
an N x N texture.
"""

from __future__ import annotations

import numpy as np

from render.engine.setup import start

mi = start()
VARIANT = mi.variant()


def _rgb() -> None:
    """Back to the RGB variant: a test of another module in this process (tests/engine/test_spectral.py) may have left the spectral one."""
    if mi.variant() != VARIANT:
        mi.set_variant(VARIANT)

#: quad corners and their glTF texture coordinates (counter-clockwise from +z)
POSITIONS = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], np.float32)
UV_GLTF = np.array([[0, 1], [1, 1], [1, 0], [0, 0]], np.float32)


def quad(bsdf: dict, emitter: dict | None = None, uv: np.ndarray = UV_GLTF) -> "mi.Mesh":
    """The quad as a Mitsuba mesh carrying ``uv`` (glTF convention) with ``bsdf`` (and ``emitter``)."""
    _rgb()
    props = mi.Properties()
    props["bsdf"] = mi.load_dict(bsdf)
    if emitter is not None:
        props["emitter"] = mi.load_dict(emitter)
    m = mi.Mesh("quad", 4, 2, props, has_vertex_texcoords=True)
    p = mi.traverse(m)
    p["vertex_positions"] = POSITIONS.ravel()
    p["faces"] = np.array([0, 1, 2, 0, 2, 3], np.uint32)
    p["vertex_texcoords"] = np.asarray(uv, np.float32).ravel()
    p.update()
    return m


def render(shape, size: int = 8, spp: int = 4, lights: dict | None = None, integrator: str = "direct",
           seed: int = 0) -> np.ndarray:
    """Linear RGB radiance (size, size, 3) of ``shape`` (a mesh or a shape dict) seen head-on."""
    _rgb()
    scene = {"type": "scene", "integrator": {"type": integrator},
             "sensor": {"type": "orthographic",
                        "to_world": mi.ScalarTransform4f().look_at(origin=[0, 0, 5], target=[0, 0, 0], up=[0, 1, 0]),
                        "film": {"type": "hdrfilm", "width": size, "height": size, "rfilter": {"type": "box"},
                                 "pixel_format": "rgb"},
                        "sampler": {"type": "independent", "sample_count": spp}},
             "quad": shape}
    scene.update(lights or {})
    return np.array(mi.render(mi.load_dict(scene), seed=seed), dtype=np.float64)
