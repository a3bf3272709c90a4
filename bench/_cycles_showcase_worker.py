"""Blender's Cycles rendering the asset showcase from its glTF files: run by bench/cycles_showcase.py, in the bpy environment.

Not part of the package: it needs ``bpy`` (``make bench-cycles`` installs it
into ``.venv-cycles``). ``python _cycles_showcase_worker.py SPEC.json OUT.npy``:
SPEC (written by bench/cycles_showcase.py) lists each asset's ``.glb`` with
its 4x4 object-to-world matrix in our frame (Y up, metres), the ground
rectangle, the constant sky's radiance, the directional sun (direction of
travel, irradiance), the pinhole camera, spp, path depth and threads. Each
file is read by Blender's own glTF importer (its materials become
Principled BSDFs, its textures and normal maps image nodes, its +Y up turned
to Blender's +Z up), then placed by our matrix. Cycles renders the whole
frame (CPU, path tracing, no denoiser, no clamping, a 1-pixel box filter)
and the radiance, (h, w, 3) float32, top row first, is saved to OUT.
"""

from __future__ import annotations

import json
import math
import os
import sys
import tempfile

# this script's folder is first on sys.path, and its bench/cycles.py would shadow Blender's own add-on `cycles`
sys.path[:] = [p for p in sys.path if os.path.abspath(p or ".") != os.path.dirname(os.path.abspath(__file__))]

import bpy  # noqa: E402
import mathutils  # noqa: E402
import numpy as np  # noqa: E402

#: our world frame (Y up) to Blender's (Z up): (x, y, z) -> (x, -z, y), the turn the glTF importer applies too
C = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, -1.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]])


def _matrix(m) -> mathutils.Matrix:
    return mathutils.Matrix([list(map(float, row)) for row in m])  # rows (a bare nested list would be read as columns)


def build(spec: dict) -> None:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    for asset in spec["assets"]:
        before = set(bpy.data.objects)
        bpy.ops.import_scene.gltf(filepath=asset["file"])
        place = _matrix(C @ np.asarray(asset["to_world"]) @ C.T)  # our object-to-world, seen in Blender's axes
        for obj in (o for o in bpy.data.objects if o not in before):
            if obj.parent is None:  # the file's root nodes; their children follow them
                obj.matrix_world = place @ obj.matrix_world

    g = spec["ground"]
    mesh = bpy.data.meshes.new("ground")
    mesh.from_pydata([tuple(C[:3, :3] @ np.asarray(v)) for v in g["vertices"]], [], [tuple(g["face"])])
    mesh.update()
    obj = bpy.data.objects.new("ground", mesh)
    scene.collection.objects.link(obj)
    mat = bpy.data.materials.new("ground")
    mat.use_nodes = True
    bsdf = mat.node_tree.nodes["Principled BSDF"]
    mat.node_tree.nodes.remove(bsdf)
    diffuse = mat.node_tree.nodes.new("ShaderNodeBsdfDiffuse")
    diffuse.inputs["Color"].default_value = (*g["reflectance"], 1.0)
    diffuse.inputs["Roughness"].default_value = 0.0
    mat.node_tree.links.new(diffuse.outputs["BSDF"], mat.node_tree.nodes["Material Output"].inputs["Surface"])
    mesh.materials.append(mat)

    world = bpy.data.worlds.new("sky")
    world.use_nodes = True
    background = world.node_tree.nodes["Background"]
    sky = spec["sky_radiance"]  # a constant sky: background colour c at strength 1 is radiance c
    background.inputs["Color"].default_value = (*sky, 1.0)
    background.inputs["Strength"].default_value = 1.0
    scene.world = world

    sun = spec["sun"]  # a sun lamp's strength is the irradiance it gives a surface facing it (W m^-2 per unit)
    peak = max(sun["irradiance"])
    data = bpy.data.lights.new("sun", type="SUN")
    data.color = tuple(c / peak for c in sun["irradiance"])
    data.energy = peak
    data.angle = 0.0  # a directional light, as Mitsuba's
    lamp = bpy.data.objects.new("sun", data)
    scene.collection.objects.link(lamp)
    travel = C[:3, :3] @ np.asarray(sun["direction"], float)
    lamp.rotation_euler = mathutils.Vector(-travel).to_track_quat("Z", "Y").to_euler()  # a sun lamp shines down its -Z

    cam = spec["camera"]
    cdata = bpy.data.cameras.new("camera")
    cdata.sensor_fit = "HORIZONTAL"
    cdata.angle = math.radians(cam["fov_deg"])
    cdata.clip_start, cdata.clip_end = 1e-3, 1e4
    cobj = bpy.data.objects.new("camera", cdata)
    scene.collection.objects.link(cobj)
    eye, target, up = (C[:3, :3] @ np.asarray(cam[k], float) for k in ("position", "look_at", "up"))
    forward = (target - eye) / np.linalg.norm(target - eye)
    right = np.cross(forward, up)
    right /= np.linalg.norm(right)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = right, np.cross(right, forward), -forward, eye  # looks down -Z, +Y up
    cobj.matrix_world = _matrix(m)
    scene.camera = cobj

    r = scene.render
    r.engine = "CYCLES"
    r.resolution_x, r.resolution_y, r.resolution_percentage = cam["width"], cam["height"], 100
    r.threads_mode, r.threads = "FIXED", int(spec["threads"])
    r.image_settings.file_format = "OPEN_EXR"
    r.image_settings.color_depth = "32"
    scene.view_settings.view_transform = "Standard"
    c = scene.cycles
    c.device = "CPU"
    c.samples = int(spec["spp"])
    c.pixel_filter_type, c.filter_width = "BOX", 1.0
    c.max_bounces = c.diffuse_bounces = c.glossy_bounces = c.transmission_bounces = int(spec["max_depth"]) - 2
    c.sample_clamp_direct = c.sample_clamp_indirect = 0.0
    c.light_sampling_threshold = 0.0
    c.use_adaptive_sampling = False
    c.use_denoising = False
    c.blur_glossy = 0.0


def main() -> int:
    spec = json.loads(open(sys.argv[1]).read())
    build(spec)
    bpy.ops.render.render()
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "render.exr")
        bpy.data.images["Render Result"].save_render(path)
        img = bpy.data.images.load(path)
        w, h = img.size
        px = np.empty(w * h * 4, np.float32)
        img.pixels.foreach_get(px)
    np.save(sys.argv[2], px.reshape(h, w, 4)[::-1, :, :3])  # Blender's rows run bottom up
    return 0


if __name__ == "__main__":
    sys.exit(main())
