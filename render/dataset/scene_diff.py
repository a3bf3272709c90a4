"""Which object and light changes between frames a loaded scene can take without reloading.

The engine says what is data (:mod:`render.engine.kernel`): through ``mi.traverse`` a frame may re-pose an object (``position``,
``rotation_deg``, ``scale``), change its area emitter's ``radiance``, the
RGB colour of a diffuse, plastic or principled material, the image of a
diffuse or plastic one, a rough conductor's roughness, a principled
material's roughness and metallic (constants), and a light's fields of
:data:`~render.engine.kernel.LIGHT_DATA_FIELDS` (position, intensity,
colour temperature, an environment map's image, rotation and scale, the
sun's direction): data only, the compiled kernels stay. Anything else
(shape, size, mesh file, material type, adding or removing an emitter,
velocity, a light's type) would need a new scene and is refused when the
dataset is planned, naming the key.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..engine.kernel import COLOUR_KEYS, LIGHT_DATA_FIELDS, POSE_FIELDS, RECOLOURABLE_MATERIALS, SCALAR_MATERIAL_PARAMETERS
from ..errors import KeyedError

if TYPE_CHECKING:
    from ..scene.description import Scene

RELOAD = "cannot change between frames without reloading the scene"


def _differing(a: dict, b: dict) -> set[str]:
    return {k for k in a if a[k] != b[k]}


def object_changes(before: Scene, after: Scene) -> dict:
    """Objects of ``after`` that differ from ``before`` in traversable fields.

    Parameters
    ----------
    before, after : render.scene.description.Scene
        Two frames' scenes (same file, per-frame ``[scene.objects]`` overrides).

    Returns
    -------
    dict of int -> (Object, Material)
        Instance id (1-based) -> the object of ``after`` and its resolved
        material, for every object that changed.

    Raises
    ------
    KeyedError
        ``scene.objects.<name>.<field>`` for a change that needs a reload.
    """
    changes = {}
    for iid, (a, b) in enumerate(zip(before.objects, after.objects), start=1):
        da, db = a.model_dump(exclude={"material"}), b.model_dump(exclude={"material"})
        changed = _differing(da, db)
        if "emitter" in changed and (a.emitter is None) != (b.emitter is None):
            raise KeyedError(f"scene.objects.{b.name}.emitter", f"{RELOAD} (an emitter cannot be added or removed)")
        other = sorted(changed - POSE_FIELDS - {"emitter"})
        if other:
            raise KeyedError(f"scene.objects.{b.name}.{other[0]}", f"{RELOAD} (only position, rotation_deg, scale, emitter radiance and RGB material colours can)")
        if changed & POSE_FIELDS and a.moves:
            raise KeyedError(f"scene.objects.{b.name}.position", "a moving object (velocity_mps, angular_velocity_dps) is posed by its motion: "
                             "it cannot also be posed per frame")
        ma, mb = before.material_of(a), after.material_of(b)
        mat_changed = _differing(ma.model_dump(), mb.model_dump())
        if mat_changed and not _material_data(ma, mb, mat_changed, b.shape):
            raise KeyedError(f"scene.objects.{b.name}.material", f"{RELOAD} (only the RGB colour or image file of a diffuse, plastic or principled material, "
                             "the roughness of a rough conductor, a principled material's roughness and metallic can)")
        if changed or mat_changed:
            changes[iid] = (b, mb)
    return changes


def _same_image(a, b) -> bool:
    """Two image textures that differ in their file at most (the pixels a bitmap texture swaps)."""
    if not all(getattr(t, "type", None) == "image" for t in (a, b)):
        return False
    return {k: v for k, v in a.model_dump().items() if k != "file"} == {k: v for k, v in b.model_dump().items() if k != "file"}


def _constant(material, field: str, value) -> bool:
    """A number (a texture's constant), or unset where unset is a constant too.

    A principled material's ``metallic`` unset is no lobe at all (Mitsuba's
    principled BSDF compiles the metallic lobe in only when it is given).
    """
    return isinstance(value, float) or value is None and not (material.type == "principled" and field == "metallic")


def _material_data(ma, mb, changed: set, shape: str) -> bool:
    """Whether a material's change from ``ma`` to ``mb`` is traversable data.

    The colour (an RGB triple, or a diffuse or plastic image's file) and the
    constant scalars of :data:`~render.engine.kernel.SCALAR_MATERIAL_PARAMETERS`.
    """
    # an asset's material is built into its shapegroup (render.engine.asset_builder): set_objects does not set it
    if ma.type != mb.type or ma.two_sided != mb.two_sided or shape in ("chessboard", "charuco", "circles_grid", "asset"):
        return False
    colour_key = COLOUR_KEYS.get(mb.type) if mb.type in RECOLOURABLE_MATERIALS else None
    scalars = SCALAR_MATERIAL_PARAMETERS.get(mb.type, {})
    for field in changed:
        a, b = getattr(ma, field), getattr(mb, field)
        if field == colour_key:
            ok = isinstance(a, list) and isinstance(b, list) or field == "color" and _same_image(a, b)
        else:
            ok = field in scalars and _constant(ma, field, a) and _constant(mb, field, b)
        if not ok:
            return False
    return True


def light_changes(before: Scene, after: Scene) -> dict:
    """Lights of ``after`` that differ from ``before`` in fields a loaded scene sets as data.

    Returns
    -------
    dict of int -> Light
        Index in the scene's lights -> the light of ``after``, for every light that changed.

    Raises
    ------
    KeyedError
        ``scene.lights.<name>.<field>`` for a change that needs a reload.
    """
    changes = {}
    for index, (a, b) in enumerate(zip(before.lights, after.lights)):
        changed = _differing(a.model_dump(), b.model_dump())
        if not changed:
            continue
        allowed = LIGHT_DATA_FIELDS.get(a.type, frozenset()) if a.type == b.type else frozenset()
        other = sorted(changed - allowed)
        if a.type == "sunsky" and (a.sun_direction is None) != (b.sun_direction is None):
            other = other or ["sun_direction"]
        if other:
            raise KeyedError(f"scene.lights.{b.name}.{other[0]}",
                             f"{RELOAD} (a {a.type} light can change {', '.join(sorted(allowed)) or 'nothing'})")
        changes[index] = b
    return changes
