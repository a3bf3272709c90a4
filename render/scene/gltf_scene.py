"""A glTF file as the whole scene (``[scene] file = "x.glb"``): its mesh nodes as objects, its KHR_lights_punctual lights.

The file becomes the scene table our TOML format would hold: one object
per mesh node of the default scene (``shape = "asset"``, ``node`` = the
node, named by the node; its placement the node's model frame,
:mod:`render.scene.asset_nodes`) and the lights of
:func:`render.scene.gltf.punctual_lights`. The file's cameras are ignored
(the config's ``[camera]`` sees the scene). Config overrides
(``[scene.objects.<node>]``) apply to it as to a TOML scene.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import SceneError
from .asset_data import AssetError


def gltf_scene_table(path: Path) -> dict:
    """The scene table (``objects``, ``lights``) of the glTF file ``path``.

    Raises
    ------
    SceneError
        ``<file>: <place in the file>: <problem>``.
    """
    from scipy.spatial.transform import Rotation

    from .asset_import import read_asset
    from .asset_nodes import mesh_nodes, node_asset

    try:
        asset = read_asset(path)
        objects = []
        for node in mesh_nodes(asset):
            frame = node_asset(asset, node)[0]
            objects.append({"name": node, "shape": "asset", "file": path.name, "node": node, "position": frame[:3, 3].tolist(),
                            "rotation_deg": Rotation.from_matrix(frame[:3, :3]).as_euler("xyz", degrees=True).tolist()})
    except AssetError as e:
        raise SceneError(f"{path}: {e}")
    return {"objects": objects, "lights": [dict(light) for light in asset.lights]}
