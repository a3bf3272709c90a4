"""Which object changes between frames a loaded scene can take without reloading.

The engine says what is data (:mod:`render.engine.kernel`): through ``mi.traverse`` a frame may re-pose an object (``position``,
``rotation_deg``, ``scale``), change its area emitter's ``radiance`` and the
RGB colour of a diffuse or plastic material: data only, the compiled kernels
stay. Anything else (shape, size, mesh file, material type, textures, adding
or removing an emitter, velocity) would need a new scene and is refused
when the dataset is planned, naming the key.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..engine.kernel import POSE_FIELDS, RECOLOURABLE_MATERIALS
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
        if mat_changed:
            colour_only = (mat_changed == {"color"} and mb.type in RECOLOURABLE_MATERIALS and b.shape not in ("chessboard", "asset")
                           and isinstance(ma.color, list) and isinstance(mb.color, list))
            if not colour_only:
                raise KeyedError(f"scene.objects.{b.name}.material", f"{RELOAD} (only the RGB colour of a diffuse or plastic material can)")
        if changed or mat_changed:
            changes[iid] = (b, mb)
    return changes
