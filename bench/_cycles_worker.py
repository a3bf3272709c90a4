"""Blender's Cycles rendering the scene bench/cycles.py describes: run by that script, in the bpy environment.

Not part of the package and not run by the suite: it needs ``bpy`` (Blender
as a Python module, 370 MB, numpy < 2), installed apart in ``.venv-cycles``
by ``make bench-cycles`` (docs/performance.md#against-cycles).

Protocol: ``python _cycles_worker.py SCENE.json``; SCENE (written by
bench/cycles.py) holds triangle meshes in the world frame (Y up, metres),
each with its diffuse reflectance or its emitted radiance (linear Rec.709
RGB), the pinhole camera (position, look-at point, horizontal field of view,
pixels), the crop rendered and the path depth. Faces wind
counter-clockwise round their front (outward) normal. Then one JSON request a line
on stdin, ``{"spp": n, "seed": s, "out": "x.npy"}``; for each, Cycles renders
the crop and saves its radiance, (h, w, 3) float32, top row first, to
``out``, and answers one line ``@@ {"seconds": t}`` on stdout (the render's
wall time, saving excluded; Blender's own log lines are other lines).

Cycles as set here: CPU, path tracing, 2 threads, ``max_bounces`` =
``max_depth - 2`` (Mitsuba's depth counts the camera segment and the one to
the light: depth 2 is direct light, Cycles' 0 bounces), no clamping, no
light threshold, no adaptive sampling, no denoiser, the default sampling
pattern (Sobol-Burley / tabulated blue noise: Blender 4.5's "Automatic"), a
1-pixel box filter as our film's, a black world.
"""

from __future__ import annotations

import json
import math
import os
import sys
import tempfile
import time

# this script's folder is first on sys.path, and its bench/cycles.py would shadow Blender's own add-on `cycles`
sys.path[:] = [p for p in sys.path if os.path.abspath(p or ".") != os.path.dirname(os.path.abspath(__file__))]

import bpy  # noqa: E402
import mathutils  # noqa: E402
import numpy as np  # noqa: E402


def _blender(p):
    """Our world frame (Y up) to Blender's (Z up): a turn of 90 degrees about x."""
    x, y, z = p
    return (x, -z, y)


def build(spec: dict) -> None:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    for i, m in enumerate(spec["meshes"]):
        mesh = bpy.data.meshes.new(f"mesh{i}")
        mesh.from_pydata([_blender(v) for v in m["vertices"]], [], [tuple(f) for f in m["faces"]])
        mesh.update()
        obj = bpy.data.objects.new(m["name"], mesh)
        scene.collection.objects.link(obj)
        mat = bpy.data.materials.new(f"mat{i}")
        mat.use_nodes = True
        nodes, links = mat.node_tree.nodes, mat.node_tree.links
        nodes.clear()
        out = nodes.new("ShaderNodeOutputMaterial")
        front = nodes.new("ShaderNodeBsdfDiffuse")
        front.inputs["Color"].default_value = (*m["reflectance"], 1.0)
        front.inputs["Roughness"].default_value = 0.0  # Lambert
        front_out = front.outputs["BSDF"]
        if m.get("radiance") is not None:
            # Cycles' emission: colour c at strength 1 is radiance c; added to the light's own diffuse reflection
            glow = nodes.new("ShaderNodeEmission")
            glow.inputs["Color"].default_value = (*m["radiance"], 1.0)
            glow.inputs["Strength"].default_value = 1.0
            add = nodes.new("ShaderNodeAddShader")
            links.new(glow.outputs["Emission"], add.inputs[0])
            links.new(front_out, add.inputs[1])
            front_out = add.outputs["Shader"]
        # Mitsuba's BSDFs and area lights are one-sided: a back face neither reflects nor emits (unless two-sided)
        back = nodes.new("ShaderNodeBsdfDiffuse")
        back.inputs["Color"].default_value = (*(m["reflectance"] if m["two_sided"] else (0.0, 0.0, 0.0)), 1.0)
        back.inputs["Roughness"].default_value = 0.0
        mix = nodes.new("ShaderNodeMixShader")
        links.new(nodes.new("ShaderNodeNewGeometry").outputs["Backfacing"], mix.inputs["Fac"])
        links.new(front_out, mix.inputs[1])
        links.new(back.outputs["BSDF"], mix.inputs[2])
        links.new(mix.outputs["Shader"], out.inputs["Surface"])
        mesh.materials.append(mat)
    world = bpy.data.worlds.new("black")
    world.use_nodes = True
    world.node_tree.nodes["Background"].inputs["Strength"].default_value = 0.0
    scene.world = world

    cam = spec["camera"]
    data = bpy.data.cameras.new("camera")
    data.sensor_fit = "HORIZONTAL"
    data.angle = math.radians(cam["fov_deg"])
    data.clip_start, data.clip_end = 1e-3, 1e3
    obj = bpy.data.objects.new("camera", data)
    scene.collection.objects.link(obj)
    eye, target = np.array(_blender(cam["position"])), np.array(_blender(cam["look_at"]))
    forward = (target - eye) / np.linalg.norm(target - eye)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = right, up, -forward, eye  # a Blender camera looks down its -Z, +Y up
    obj.matrix_world = mathutils.Matrix([list(row) for row in m])  # rows (a bare nested list would be read as columns)
    scene.camera = obj

    r = scene.render
    r.engine = "CYCLES"
    r.resolution_x, r.resolution_y, r.resolution_percentage = cam["width"], cam["height"], 100
    r.pixel_aspect_x = r.pixel_aspect_y = 1.0
    x0, y0, w, h = spec["crop"]  # pixels, top-left origin; Blender's border is fractions from the bottom left
    W, H = cam["width"], cam["height"]
    r.use_border, r.use_crop_to_border = True, True
    r.border_min_x, r.border_max_x = x0 / W, (x0 + w) / W
    r.border_min_y, r.border_max_y = (H - y0 - h) / H, (H - y0) / H
    r.threads_mode, r.threads = "FIXED", int(spec["threads"])
    r.filter_size = 1.0  # the film filter's width (px); the type below
    r.image_settings.file_format = "OPEN_EXR"
    r.image_settings.color_depth = "32"
    r.image_settings.exr_codec = "NONE"
    scene.view_settings.view_transform = "Standard"
    c = scene.cycles
    c.device = "CPU"
    c.pixel_filter_type = "BOX"
    c.filter_width = 1.0
    c.max_bounces = c.diffuse_bounces = int(spec["max_depth"]) - 2
    c.glossy_bounces = c.transmission_bounces = c.volume_bounces = c.transparent_max_bounces = c.max_bounces
    c.sample_clamp_direct = c.sample_clamp_indirect = 0.0
    c.light_sampling_threshold = 0.0
    c.use_adaptive_sampling = False
    c.use_denoising = False
    c.caustics_reflective = c.caustics_refractive = True
    c.blur_glossy = 0.0


def render(spp: int, seed: int, out: str, scratch: str) -> float:
    scene = bpy.context.scene
    scene.cycles.samples = int(spp)
    scene.cycles.seed = int(seed) % 2**31  # Cycles' seed is a signed 32-bit integer
    t0 = time.perf_counter()
    bpy.ops.render.render()
    seconds = time.perf_counter() - t0
    path = os.path.join(scratch, "render.exr")
    bpy.data.images["Render Result"].save_render(path)
    img = bpy.data.images.load(path)
    w, h = img.size
    px = np.empty(w * h * 4, np.float32)
    img.pixels.foreach_get(px)
    bpy.data.images.remove(img)
    np.save(out, px.reshape(h, w, 4)[::-1, :, :3])  # Blender's rows run bottom up
    return seconds


def main() -> int:
    spec = json.loads(open(sys.argv[1]).read())
    build(spec)
    with tempfile.TemporaryDirectory() as scratch:
        for line in sys.stdin:
            if not line.strip():
                continue
            job = json.loads(line)
            seconds = render(job["spp"], job["seed"], job["out"], scratch)
            print("@@ " + json.dumps({"seconds": seconds}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
